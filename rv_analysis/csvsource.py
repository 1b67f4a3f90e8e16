"""Real rig data from a DAQ's CSV (or Parquet) export, through a small mapping YAML, into the same sample blocks as
the rig's.

A mapping (see examples/rig_csv_mapping.yaml):

    delimiter: ";"          # default ","
    decimal: ","            # default "."
    header_rows: 1          # lines before the data (the last of them may hold the column names)
    time: {column: t, unit: ms}      # or: sample_rate_hz: 5000
    ratio: 81               # reduction ratio (needed to rebuild angles from a TE column)
    rated_torque_nm: 412
    channels:
      output_angle: {column: phi_out, unit: deg}
      input_speed: {column: n_in, unit: rpm}      # integrated to the input angle when no input angle is logged
      output_torque: {column: T_out, unit: Nm}
      te: {column: TE, unit: arcsec}              # TE already computed by the rig: theta_out - theta_in / i
      housing_accel: {column: acc, unit: g}       # one axis (mapped to the tangential axis)
      case_temperature: {column: T_case, unit: C} # the case (or oil) thermometer: the temperature stream

Channels: input_angle, output_angle, input_speed, te, input_torque, output_torque, housing_accel (or housing_accel_x/
_y/_z), case_temperature. Units: rad, deg, arcmin, arcsec; rpm, rad/s; Nm, kNm; m/s^2, g; C, K. Extra columns are
kept out. Angles: the input from input_angle, else from (output_angle - te) * i, else by integrating input_speed; the
output from output_angle, else from te + input / i. A Parquet export (read_parquet) takes the same mapping, its
columns by name or index; delimiter, decimal and header_rows do not apply.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path

import numpy as np

from rv_msgs_py.blocks import SampleBlock
from rv_msgs_py.files import YamlFileError, read_yaml
from rv_msgs_py.units import (RAD_PER_ARCMIN, RAD_PER_ARCSEC, RAD_PER_DEG, RAD_S_PER_RPM, STANDARD_GRAVITY_M_S2,
                              ZERO_CELSIUS_K)

UNITS = {"rad": 1.0, "deg": RAD_PER_DEG, "arcmin": RAD_PER_ARCMIN, "arcsec": RAD_PER_ARCSEC,
         "rpm": RAD_S_PER_RPM, "rad/s": 1.0, "Nm": 1.0, "N.m": 1.0, "kNm": 1e3, "m/s^2": 1.0,
         "g": STANDARD_GRAVITY_M_S2, "s": 1.0, "ms": 1e-3, "C": 1.0, "K": 1.0}
UNIT_OFFSETS = {"C": ZERO_CELSIUS_K}  # SI = value * UNITS[unit] + offset (degrees Celsius to K)
CHANNEL_UNITS = {"input_angle": ("rad", "deg", "arcmin", "arcsec"), "output_angle": ("rad", "deg", "arcmin", "arcsec"),
                 "te": ("rad", "deg", "arcmin", "arcsec"), "input_speed": ("rpm", "rad/s"),
                 "input_torque": ("Nm", "N.m", "kNm"), "output_torque": ("Nm", "N.m", "kNm"),
                 "housing_accel": ("m/s^2", "g"), "housing_accel_x": ("m/s^2", "g"),
                 "housing_accel_y": ("m/s^2", "g"), "housing_accel_z": ("m/s^2", "g"), "case_temperature": ("C", "K")}


class MappingError(ValueError):
    """A mapping or CSV file that cannot be read as described; the message names the field or the line."""


def load_mapping(path: str | Path) -> dict:
    try:
        m = read_yaml(path, "mapping")
    except YamlFileError as exc:
        raise MappingError(str(exc)) from None
    if not isinstance(m, dict) or not isinstance(m.get("channels"), dict) or not m["channels"]:
        raise MappingError(f"{path}: a mapping needs a 'channels' mapping")
    problems = []
    for ch, spec in m["channels"].items():
        if ch not in CHANNEL_UNITS:
            problems.append(f"channels.{ch}: unknown channel (known: {', '.join(CHANNEL_UNITS)})")
        elif not isinstance(spec, dict) or "column" not in spec:
            problems.append(f"channels.{ch}: needs a column")
        elif spec.get("unit", CHANNEL_UNITS[ch][0]) not in CHANNEL_UNITS[ch]:
            problems.append(f"channels.{ch}.unit = {spec.get('unit')!r}: allowed {', '.join(CHANNEL_UNITS[ch])}")
    if "time" not in m and "sample_rate_hz" not in m:
        problems.append("give time: {column, unit: s|ms} or sample_rate_hz")
    if "time" in m and (not isinstance(m["time"], dict) or m["time"].get("unit", "s") not in ("s", "ms")):
        problems.append(f"time = {m.get('time')!r}: needs column and unit s or ms")
    if problems:
        raise MappingError(f"{path}: " + "; ".join(problems))
    return m


def read_csv(csv_path: str | Path, mapping: dict) -> dict[str, SampleBlock]:
    """The CSV's channels as whole-run blocks ('encoders', 'torque', 'accel' as available)."""
    p = Path(csv_path)
    try:
        lines = p.read_text(encoding="utf-8", errors="strict").splitlines()
    except (OSError, UnicodeDecodeError) as exc:
        raise MappingError(f"{p}: cannot read: {exc}") from None
    delim = mapping.get("delimiter", ",")
    dec = mapping.get("decimal", ".")
    skip = int(mapping.get("header_rows", 1))
    if len(lines) <= skip:
        raise MappingError(f"{p}: no data rows after {skip} header row(s)")
    names = [c.strip() for c in lines[skip - 1].split(delim)] if skip else []
    data_lines = [(i, line) for i, line in enumerate(lines[skip:], start=skip + 1) if line.strip()]
    width = len(names) if names else len(data_lines[0][1].split(delim)) if data_lines else 0
    # the time column's text too, for the step it is printed in (a time column the file lacks: col() below says
    # so, after the rows' own problems)
    try:
        k_time = _column_index(p, mapping["time"]["column"], names, width) if "time" in mapping else None
    except MappingError:
        k_time = None
    rows, time_text = [], []
    for i, line in data_lines:
        cells = line.split(delim)
        try:
            rows.append([float(c.strip().replace(dec, ".")) if c.strip() else math.nan for c in cells])
        except ValueError:
            raise MappingError(f"{p}: line {i}: not numbers: {line[:80]!r}") from None
        if k_time is not None and k_time < len(cells):
            time_text.append(cells[k_time])
    if any(len(r) != width for r in rows):
        bad = next(i for i, r in enumerate(rows) if len(r) != width)
        raise MappingError(f"{p}: line {bad + skip + 1}: {len(rows[bad])} fields, expected {width}")
    table = np.array(rows, float)

    def col(spec: dict) -> np.ndarray:
        return table[:, _column_index(p, spec["column"], names, width)]

    time = (col(mapping["time"]), _printed_quantum(time_text, dec)) if "time" in mapping else None
    return _blocks_from_columns(p, mapping, col, len(table), time)


def _printed_quantum(cells: list[str], decimal: str) -> float:
    """The coarsest step in which a column's numbers are printed ('0.039' and '0.040': 0.001; '3.9e-05': 1e-06), in
    the column's unit: a time column printed to microseconds steps by 39 or 40 us at 25.6 kHz."""
    quantum = 0.0
    for c in cells:
        text = c.strip().lower()
        mantissa, _, exponent = text.partition("e")
        decimals = len(mantissa.partition(decimal)[2]) if decimal in mantissa else 0
        try:
            quantum = max(quantum, 10.0 ** (int(exponent or 0) - decimals))
        except ValueError:
            continue  # not a plain number (the parse above said which); no quantum from it
    return quantum


def _column_index(p: Path, column: int | str, names: list[str], width: int) -> int:
    """The index of a mapping's column (by index, or by name among the file's column names) in a table of width
    columns; MappingError naming the file where there is none."""
    if isinstance(column, int):
        if not 0 <= column < width:
            raise MappingError(f"{p}: no column {column} (it has {width})")
        return column
    if column not in names:
        raise MappingError(f"{p}: no column {column!r} (columns: {', '.join(names)})")
    return names.index(column)


def read_parquet(path: str | Path, mapping: dict) -> dict[str, SampleBlock]:
    """A DAQ's Parquet export, through the same mapping as a CSV (columns by name or index; delimiter, decimal and
    header_rows do not apply): the same blocks as read_csv. Only the mapped columns are read; each must be numeric
    (a null is NaN)."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    p = Path(path)
    try:
        pf = pq.ParquetFile(p)
        names = list(pf.schema_arrow.names)
    except (OSError, pa.ArrowException) as exc:
        raise MappingError(f"{p}: not a readable Parquet file ({exc})") from None
    if pf.metadata.num_rows == 0:
        raise MappingError(f"{p}: no data rows")

    def column(spec: dict) -> tuple[np.ndarray, object]:
        c = names[_column_index(p, spec["column"], names, len(names))]
        try:
            arr = pf.read(columns=[c]).column(0)
        except (OSError, pa.ArrowException) as exc:
            raise MappingError(f"{p}: column {c!r} cannot be read ({exc})") from None
        if not (pa.types.is_integer(arr.type) or pa.types.is_floating(arr.type)):
            raise MappingError(f"{p}: column {c!r} is {arr.type}, not numbers")
        return arr.to_numpy(zero_copy_only=False), arr.type

    time = None
    if "time" in mapping:  # the step its numbers are stored in: an integer's 1, a float's spacing at its largest
        t, kind = column(mapping["time"])
        quantum = 1.0 if pa.types.is_integer(kind) else \
            float(np.spacing(np.max(np.abs(t[np.isfinite(t)]), initial=0.0).astype(t.dtype)))
        time = (t.astype(float), quantum)
    return _blocks_from_columns(p, mapping, lambda spec: column(spec)[0].astype(float), pf.metadata.num_rows, time)


def _blocks_from_columns(p: Path, mapping: dict, col: Callable[[dict], np.ndarray], n: int,
                         time: tuple[np.ndarray, float] | None) -> dict[str, SampleBlock]:
    """The mapped channels as whole-run blocks; col(spec) gives a mapped column's values, n rows; time: the time
    column's values and the step they are printed or stored in, both in its unit (None without a time column)."""
    if time is not None:
        unit = UNITS[mapping["time"].get("unit", "s")]
        t = time[0] * unit
        quantum_s = time[1] * unit
        dt = np.diff(t)
        if len(t) < 2 or np.any(dt <= 0):
            coarse = f" (it is printed to {quantum_s:g} s, a sample's step or coarser: give sample_rate_hz)" \
                if len(t) >= 2 and quantum_s > 0 and np.any(dt == 0) else ""
            raise MappingError(f"{p}: time column is not strictly increasing{coarse}")
        # equally spaced samples printed to a quantum: the span gives the period, each step is within a quantum of it
        period = float((t[-1] - t[0]) / (len(t) - 1))
        tol = max(0.01 * period, quantum_s * (1.0 + 1e-9))
        if np.max(np.abs(dt - period)) > tol:
            raise MappingError(f"{p}: samples are not equally spaced (period {period:g} s, worst step "
                               f"{dt[np.argmax(np.abs(dt - period))]:g} s" +
                               (f", the times printed to {quantum_s:g} s" if quantum_s else "") +
                               "): resample before import")
        t0 = float(t[0])
    else:
        period, t0 = 1.0 / float(mapping["sample_rate_hz"]), 0.0
    units = {k: v.get("unit", CHANNEL_UNITS[k][0]) for k, v in mapping["channels"].items()}
    ch = {k: col(v) * UNITS[units[k]] + UNIT_OFFSETS.get(units[k], 0.0) for k, v in mapping["channels"].items()}
    ratio = mapping.get("ratio")
    out: dict[str, SampleBlock] = {}
    r = float(ratio) if ratio else None
    th_in, th_out = ch.get("input_angle"), ch.get("output_angle")
    if th_in is None and th_out is not None and "te" in ch and r:
        th_in = (th_out - ch["te"]) * r  # exact: the rig's own TE and output encoder
    if th_in is None and "input_speed" in ch:
        w = ch["input_speed"]
        th_in = np.concatenate([[0.0], np.cumsum(0.5 * (w[1:] + w[:-1]) * period)])
    if th_out is None and "te" in ch and th_in is not None:
        if not r:
            raise MappingError("the output angle is rebuilt from TE: give ratio in the mapping")
        th_out = ch["te"] + th_in / r
    if th_in is not None and th_out is not None:
        out["encoders"] = SampleBlock("encoders", t0, period, 0, ("input_angle_rad", "output_angle_rad"),
                                      ("rad", "rad"), np.column_stack([th_in, th_out]))
    if "output_torque" in ch:
        if "input_torque" in ch:
            out["torque"] = SampleBlock("torque", t0, period, 0, ("input_torque_nm", "output_torque_nm"),
                                        ("N.m", "N.m"), np.column_stack([ch["input_torque"], ch["output_torque"]]))
        else:  # many rigs log the load side only
            out["torque"] = SampleBlock("torque", t0, period, 0, ("output_torque_nm",), ("N.m",),
                                        ch["output_torque"][:, None])
    acc_axes = [ch.get(f"housing_accel_{a}") for a in "xyz"]
    if "housing_accel" in ch:
        acc_axes = [np.zeros(n), ch["housing_accel"], np.zeros(n)]
    if any(a is not None for a in acc_axes):
        acc = np.column_stack([a if a is not None else np.zeros(n) for a in acc_axes])
        out["accel"] = SampleBlock("accel", t0, period, 0, ("housing_accel_x_m_s2", "housing_accel_y_m_s2",
                                                            "housing_accel_z_m_s2"), ("m/s^2",) * 3, acc)
    if "case_temperature" in ch:
        out["temperature"] = SampleBlock("temperature", t0, period, 0, ("case_temperature_k",), ("K",),
                                         ch["case_temperature"][:, None])
    if not out:
        raise MappingError(f"{p}: the mapped channels give no stream (need angles, torque, acceleration or "
                           "temperature)")
    return out
