"""A study file: preset, operating point, figures, and a grid or a Monte Carlo draw of parameters. Every problem is
reported before any case runs, naming the field, the value and the rule."""

from __future__ import annotations

import dataclasses
import math
import typing
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from rv_rig.studies import shipped_studies, shipped_study_file
from rv_sim_node.dynamics import SteadyCase
from rv_sim_node.dynamics.integrator import SETTING_RULES
from rv_sim_node.params import ParameterError, Problem, load_reducer
from rv_sim_node.params.reducer import Reducer
from rv_sim_node.params.schema import _find_key, check_range_as_given, range_problems, rule_problems
from rv_sim_node.params.yamlfile import read_yaml_file, require_mapping

# the figures that need the study's stiffness_lowpass_hz
LOWPASS_FIGURES = ("dynamic_stiffness_lowpass_mean_nm_per_arcmin", "dynamic_stiffness_lowpass_pp_nm_per_arcmin")
# input_torque_mean_nm: the drive's mean torque over the window (at no load: the no-load running torque)
FIGURES = ("dynamic_stiffness_mean_nm_per_arcmin", "dynamic_stiffness_pp_nm_per_arcmin", "te_pp_arcsec",
           "te_rms_arcsec", "twist_mean_arcmin", "efficiency", "input_torque_mean_nm") + LOWPASS_FIGURES
SECTIONS = ("first_stage", "second_stage", "cranks", "carrier", "housing", "rig", "errors", "friction")
OPERATING_POINT = "operating_point"  # the section a grid or a draw may vary besides the reducer's: speed and load
RPM_TO_RAD_S = 2.0 * math.pi / 60.0
MAX_INPUT_RPM = 20000.0
MAX_LOAD_RATED = 5.0  # the largest load a study may ask for, in units of the rated torque


@dataclass(frozen=True)
class ParamRef:
    """A study parameter: 'section.key' as written (edge unit allowed; a nested section's path joined by dots,
    'friction.crank_bearings.coefficient'), the SI field, and the factor and the offset to SI (SI = value * factor +
    offset: an offset only for degrees Celsius)."""

    name: str
    section: str  # dotted path from the reducer: "errors", "friction.crank_bearings"
    field: str
    factor: float
    meta: dict
    offset: float = 0.0

    def to_si(self, value: float) -> float:
        """A value in the study's unit (the key's suffix) in SI."""
        return value * self.factor + self.offset

    def from_si(self, value_si: Any) -> Any:
        """A value (or an array of them) in SI in the study's unit."""
        return (value_si - self.offset) / self.factor

    def checked_si(self, path: str, value: float, problems: list[Problem]) -> float:
        """to_si(value), with a problem at path where it lies outside the field's range (said in both units)."""
        value_si = self.to_si(value)
        check_range_as_given(path, value, value_si, self.meta, problems, self.factor, self.offset)
        return value_si


@dataclass
class Distribution:
    kind: str  # normal | uniform
    a: float  # mean or low (SI)
    b: float  # std or high (SI)


INTEGRATOR_SETTINGS = ("resolve_hz", "points_per_period")  # a study's `integrator` block may set these


@dataclass
class Study:
    name: str
    preset: str
    reducer: Reducer
    input_rpm: float
    load_nm: float
    duration_s: float
    settle_s: float
    figures: list[str]
    params: list[ParamRef]
    mode: str  # one_at_a_time | full_factorial | monte_carlo
    values: dict[str, list[float]] = field(default_factory=dict)  # SI, grids
    distributions: dict[str, Distribution] = field(default_factory=dict)
    samples: int = 0
    seed: int = 0
    specs: dict[str, dict] = field(default_factory=dict)  # figure: {min: .., max: ..}
    paper_slopes: dict[str, float] = field(default_factory=dict)
    description: str = ""
    source: str = ""
    stiffness_lowpass_hz: float | None = None  # cut-off of the low-pass stiffness figures (Hz)
    paper_slopes_figure: str = ""  # the figure whose slopes paper_slopes gives
    integrator: dict[str, float] = field(default_factory=dict)  # Simulator settings (resolve_hz, points_per_period)


def _operating_point_param(reducer: Reducer, name: str, key: str) -> ParamRef:
    """operating_point.input_rpm (SI: the input speed in rad/s), .load_nm or .load_percent_rated (SI: the load in
    N.m), each with its allowed range in SI."""
    rated = reducer.rated.torque_nm
    load_meta = {"lo": -MAX_LOAD_RATED * rated, "hi": MAX_LOAD_RATED * rated, "lo_open": False, "hi_open": False,
                 "doc": f"braking load at the output, N.m (at most {MAX_LOAD_RATED:g} x rated either way)"}
    if key == "input_rpm":
        return ParamRef(name, OPERATING_POINT, "input_speed_rad_s", RPM_TO_RAD_S,
                        {"lo": 0.0, "hi": MAX_INPUT_RPM * RPM_TO_RAD_S, "lo_open": True, "hi_open": False,
                         "doc": "imposed input speed, rad/s"})
    if key == "load_nm":
        return ParamRef(name, OPERATING_POINT, "load_nm", 1.0, load_meta)
    if key == "load_percent_rated":
        return ParamRef(name, OPERATING_POINT, "load_nm", rated / 100.0, load_meta)
    raise ValueError(f"unknown parameter {key!r} in {OPERATING_POINT} (fields: input_rpm, load_nm, "
                     "load_percent_rated)")


def case_operating_point(study: Study, values_si: dict[str, float]) -> tuple[float, float]:
    """(input_rpm, load_nm) of a case: the study's operating point with the case's operating-point parameters."""
    rpm, load = study.input_rpm, study.load_nm
    for ref in study.params:
        if ref.section == OPERATING_POINT and ref.name in values_si:
            if ref.field == "input_speed_rad_s":
                rpm = values_si[ref.name] / RPM_TO_RAD_S
            else:
                load = values_si[ref.name]
    return rpm, load


def resolve_param(reducer: Reducer, name: str) -> ParamRef:
    """'errors.e_rep_mm', 'friction.crank_bearings.coefficient', 'operating_point.input_rpm' -> ParamRef, or
    ValueError naming what is unknown."""
    if "." not in name:
        raise ValueError("must be section.field (sections: " + ", ".join(SECTIONS + (OPERATING_POINT,)) + ")")
    section, key = name.rsplit(".", 1)
    if section == OPERATING_POINT:
        return _operating_point_param(reducer, name, key)
    top = section.split(".")[0]
    if top not in SECTIONS:
        raise ValueError(f"unknown section {top!r} (sections: {', '.join(SECTIONS + (OPERATING_POINT,))})")
    obj = reducer
    for part in section.split("."):
        sub = getattr(obj, part, None) if dataclasses.is_dataclass(obj) else None
        if sub is None or not dataclasses.is_dataclass(sub):
            inner = [f.name for f in dataclasses.fields(obj) if dataclasses.is_dataclass(getattr(obj, f.name))]
            raise ValueError(f"unknown section {part!r} in {section} (sections there: {', '.join(inner) or 'none'})")
        obj = sub
    hints = typing.get_type_hints(type(obj))
    for f in dataclasses.fields(obj):
        found, factor, offset = _find_key(f.name, {key: 1})
        if found == key:
            # a float, or an optional one (float | None: e.g. a bearing group's diameters, none by default)
            if hints[f.name] not in (float, float | None):
                raise ValueError(f"{section}.{f.name} is not a number field")
            return ParamRef(name, section, f.name, factor, dict(f.metadata), offset)
    raise ValueError(f"unknown parameter {key!r} in {section} (fields: "
                     f"{', '.join(f.name for f in dataclasses.fields(obj))})")


def apply(reducer: Reducer, values_si: list[tuple[ParamRef, float]]) -> Reducer:
    """The reducer with the given parameters set (SI values); the operating point's are not the reducer's
    (case_operating_point)."""
    for ref, v in values_si:
        if ref.section != OPERATING_POINT:
            reducer = _replaced(reducer, ref.section.split(".") + [ref.field], v)
    return reducer


def apply_settings(reducer: Reducer, settings: list[str], source: str = "the command line") -> Reducer:
    """The reducer with each setting 'section.key=value' applied: a study's parameter names and edge units by suffix
    (friction.case_temperature_c=0, errors.e_rep_um=5), numbers only, each checked against its field's range, then
    the whole reducer against the cross-field rules (schema.rule_problems). ParameterError names every problem."""
    problems: list[Problem] = []
    values: list[tuple[ParamRef, float]] = []
    for text in settings:
        name, sep, raw = (part.strip() for part in text.partition("="))
        path = f"--set {name}"
        if not sep or not name:
            problems.append(Problem("--set", text, "must be section.key=value (e.g. friction.case_temperature_c=0)"))
            continue
        try:
            ref = resolve_param(reducer, name)
        except ValueError as exc:
            problems.append(Problem(path, raw, str(exc)))
            continue
        if ref.section == OPERATING_POINT:
            problems.append(Problem(path, raw, "not a reducer field: the run's speed and load are --input-rpm and "
                                               "--load-nm"))
            continue
        try:
            x = _num(problems, path, float(raw))
        except ValueError:
            problems.append(Problem(path, raw, "must be a number"))
            continue
        if x is not None:
            values.append((ref, ref.checked_si(path, x, problems)))
    if problems:
        raise ParameterError(source, problems)
    changed = apply(reducer, values)
    problems = rule_problems(changed)
    if problems:
        raise ParameterError(source, problems)
    return changed


def _replaced(obj: object, path: list[str], value: float) -> object:
    """A copy of dataclass obj with the field at path (names, outermost first) set to value."""
    head = path[0]
    new = value if len(path) == 1 else _replaced(getattr(obj, head), path[1:], value)
    return dataclasses.replace(obj, **{head: new})


def _num(problems: list[Problem], path: str, v: object, positive: bool = False, nonneg: bool = False
         ) -> float | None:
    """v as a float; None, with a problem at path, when it is not a finite number (a problem too where positive or
    nonneg asks for a sign it lacks)."""
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        problems.append(Problem(path, v, "must be a finite number"))
        return None
    if positive and v <= 0:
        problems.append(Problem(path, v, "must be positive"))
    if nonneg and v < 0:
        problems.append(Problem(path, v, "must not be negative"))
    return float(v)


def _parameters(reducer: Reducer, section: str, block: object, shape: str, problems: list[Problem]
                ) -> Iterator[tuple[str, str, ParamRef, object]]:
    """(name, path, ParamRef, spec) for each entry of <section>.parameters that names a known parameter; a missing
    or empty mapping and an unknown parameter become problems."""
    mapping = block.get("parameters") if isinstance(block, dict) else None
    if not isinstance(mapping, dict) or not mapping:
        problems.append(Problem(f"{section}.parameters", mapping, f"must be a non-empty mapping of {shape}"))
        return
    for name, spec in mapping.items():
        path = f"{section}.parameters.{name}"
        try:
            yield name, path, resolve_param(reducer, name), spec
        except ValueError as exc:
            problems.append(Problem(path, name, str(exc)))


def _integrator_settings(block: object, problems: list[Problem]) -> dict[str, float]:
    """The study's `integrator` block: the step settings of its runs (rv_sim_node.dynamics.Simulator's resolve_hz,
    points_per_period), each in its allowed range; none given: the fidelity's defaults."""
    if block is None:
        return {}
    if not isinstance(block, dict):
        problems.append(Problem("integrator", block,
                                f"must be a mapping of settings ({', '.join(INTEGRATOR_SETTINGS)})"))
        return {}
    out: dict[str, float] = {}
    for key, value in block.items():
        if key not in INTEGRATOR_SETTINGS:
            problems.append(Problem(f"integrator.{key}", value,
                                    f"unknown setting (known: {', '.join(INTEGRATOR_SETTINGS)})"))
            continue
        found = range_problems({key: value}, SETTING_RULES)
        problems.extend(dataclasses.replace(p, field=f"integrator.{p.field}") for p in found)
        if not found:
            out[key] = float(value)
    return out


def _beside(study_file: str, preset: str) -> str:
    """A reducer file named by a relative path is the study file's neighbour (`preset: my_rv.yaml` beside
    designs/k_study.yaml), where it is there; else the path as given (from the working directory), or a preset's
    name. It was the working directory's only: the same study run from elsewhere could not find its reducer."""
    p = Path(preset)
    if p.suffix.lower() in (".yaml", ".yml") and not p.is_absolute():
        beside = Path(study_file).parent / p
        if beside.is_file():
            return str(beside)
    return preset


def parse_study(data: object, source: str) -> Study:
    problems: list[Problem] = []
    data = require_mapping(data, source)
    known = {"name", "description", "source", "preset", "operating_point", "figures", "grid", "monte_carlo",
             "specs", "paper_slopes", "paper_slopes_figure", "stiffness_lowpass_hz", "integrator"}
    for k in sorted(set(data) - known):
        problems.append(Problem(k, data[k], f"unknown field (known: {', '.join(sorted(known))})"))
    preset = data.get("preset")
    if not isinstance(preset, str) or not preset.strip():
        problems.append(Problem("preset", preset, "required: a preset name (rv-rig presets) or a reducer YAML file"))
        raise ParameterError(source, problems)
    preset = _beside(source, preset)
    try:
        reducer = load_reducer(preset)
    except ParameterError as exc:  # the preset's own problems, each named, with the study's found so far
        problems += [Problem("preset", preset,
                             p.reason if p.field == "preset" else f"{p.field} = {p.value!r}: {p.reason}")
                     for p in exc.problems]
        raise ParameterError(source, problems) from None
    op = data.get("operating_point") or {}
    rpm = _num(problems, "operating_point.input_rpm", op.get("input_rpm"), positive=True)
    if "load_nm" in op:
        load = _num(problems, "operating_point.load_nm", op["load_nm"])
    else:
        pct = _num(problems, "operating_point.load_percent_rated", op.get("load_percent_rated", 100.0))
        load = (pct or 0.0) / 100.0 * reducer.rated.torque_nm
    dur = _num(problems, "operating_point.duration_s", op.get("duration_s", 0.13), positive=True)
    settle = _num(problems, "operating_point.settle_s", op.get("settle_s", 0.02), nonneg=True)
    if dur is not None and settle is not None and settle >= dur:
        problems.append(Problem("operating_point.settle_s", settle, "must be shorter than duration_s"))
    figs = data.get("figures") or list(FIGURES[:2])
    for f in figs:
        if f not in FIGURES:
            problems.append(Problem("figures", f, f"unknown figure (known: {', '.join(FIGURES)})"))
    lowpass_hz = None
    if "stiffness_lowpass_hz" in data:
        lowpass_hz = _num(problems, "stiffness_lowpass_hz", data["stiffness_lowpass_hz"], positive=True)
        nyquist = 0.5 * SteadyCase.output_rate_hz
        if lowpass_hz is not None and lowpass_hz >= nyquist:
            problems.append(Problem("stiffness_lowpass_hz", lowpass_hz,
                                    f"out of range, allowed (0, {nyquist:g}) Hz (below the output's Nyquist)"))
    elif any(f in LOWPASS_FIGURES for f in figs):
        problems.append(Problem("stiffness_lowpass_hz", None,
                                f"missing: the figures {', '.join(f for f in figs if f in LOWPASS_FIGURES)} "
                                "need a cut-off (Hz)"))
    integrator = _integrator_settings(data.get("integrator"), problems)
    paper_figure = str(data.get("paper_slopes_figure", ""))
    if data.get("paper_slopes") and paper_figure not in figs:
        problems.append(Problem("paper_slopes_figure", data.get("paper_slopes_figure"),
                                "paper_slopes need the figure they are slopes of, one of the study's figures "
                                f"({', '.join(figs)})"))
    grid, mc = data.get("grid"), data.get("monte_carlo")
    if (grid is None) == (mc is None):
        problems.append(Problem("grid/monte_carlo", None, "give exactly one of grid or monte_carlo"))
    params: list[ParamRef] = []
    values: dict[str, list[float]] = {}
    dists: dict[str, Distribution] = {}
    mode, samples, seed = "", 0, 0
    if grid is not None:
        mode = grid.get("mode", "one_at_a_time") if isinstance(grid, dict) else ""
        if mode not in ("one_at_a_time", "full_factorial"):
            problems.append(Problem("grid.mode", mode, "must be one_at_a_time or full_factorial"))
        for name, path, ref, vals in _parameters(reducer, "grid", grid, "parameter: [values]", problems):
            if not isinstance(vals, list) or not vals:
                problems.append(Problem(path, vals, "empty grid: give a non-empty list of values"))
                continue
            si = []
            for i, v in enumerate(vals):
                x = _num(problems, f"{path}[{i}]", v)
                if x is not None:
                    si.append(ref.checked_si(f"{path}[{i}]", x, problems))
            params.append(ref)
            values[name] = si
    if mc is not None:
        mode = "monte_carlo"
        if not isinstance(mc, dict):
            mc = {}
            problems.append(Problem("monte_carlo", mc, "must be a mapping"))
        samples = mc.get("samples", 0)
        if isinstance(samples, bool) or not isinstance(samples, int) or samples < 1:
            problems.append(Problem("monte_carlo.samples", samples, "must be a positive integer"))
        seed = mc.get("seed", 0)
        if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
            problems.append(Problem("monte_carlo.seed", seed, "must be a non-negative integer"))
        for name, path, ref, d in _parameters(reducer, "monte_carlo", mc, "parameter: {dist: ...}", problems):
            if not isinstance(d, dict) or d.get("dist") not in ("normal", "uniform"):
                hint = f" (the key is dist; this one has {', '.join(map(str, d))})" \
                    if isinstance(d, dict) and "dist" not in d and d else ""
                problems.append(Problem(f"{path}.dist", d.get("dist") if isinstance(d, dict) else d,
                                        "must be normal (mean, tolerance = 3 sigma) or uniform (low, high)" + hint))
                continue
            keys = {"dist", "mean", "tolerance"} if d["dist"] == "normal" else {"dist", "low", "high"}
            for k in sorted(set(d) - keys, key=str):
                problems.append(Problem(f"{path}.{k}", d[k], f"unknown key of a {d['dist']} distribution "
                                                             f"(known: {', '.join(sorted(keys))})"))
            if d["dist"] == "normal":
                mean = _num(problems, f"{path}.mean", d.get("mean", 0.0))
                tol = _num(problems, f"{path}.tolerance", d.get("tolerance"), nonneg=True)
                if mean is not None and tol is not None:
                    dists[name] = Distribution("normal", ref.to_si(mean), tol / 3.0 * ref.factor)
            else:
                lo = _num(problems, f"{path}.low", d.get("low"))
                hi = _num(problems, f"{path}.high", d.get("high"))
                if lo is not None and hi is not None:
                    if hi < lo:
                        problems.append(Problem(f"{path}.high", hi, f"must not be below low ({lo})"))
                    dists[name] = Distribution("uniform", ref.to_si(lo), ref.to_si(hi))
            params.append(ref)
    loads = [p.name for p in params if p.section == OPERATING_POINT and p.field == "load_nm"]
    if len(loads) > 1:
        problems.append(Problem(loads[1], None, f"the load is varied twice ({', '.join(loads)}): give one"))
    specs = data.get("specs") or {}
    for f, sp in specs.items():
        if f not in FIGURES or not isinstance(sp, dict) or not set(sp) <= {"min", "max"}:
            problems.append(Problem(f"specs.{f}", sp, "must be figure: {min: x, max: y}"))
    if problems:
        raise ParameterError(source, problems)
    return Study(str(data.get("name", Path(source).stem)), str(data["preset"]), reducer, rpm, load, dur, settle,
                 list(figs), params, mode, values, dists, int(samples), int(seed), dict(specs),
                 dict(data.get("paper_slopes") or {}), str(data.get("description", "")), str(data.get("source", "")),
                 lowpass_hz, paper_figure, integrator)


def load_study(path: str | Path) -> Study:
    """A study from a YAML file, or a shipped one by name (shipped_studies)."""
    p = Path(path)
    if not p.exists():
        q = shipped_study_file(str(path))
        if q is None:
            raise ParameterError(str(path), [Problem("<file>", str(path), "no such study file or shipped study "
                                                     f"(shipped: {', '.join(shipped_studies())})")])
        p = q
    return parse_study(read_yaml_file(p, "study"), str(p))


@dataclass(frozen=True)
class Case:
    index: int
    values: dict[str, float]  # study parameter name -> SI value
    seed: int


def cases(study: Study) -> list[Case]:
    """Every case of the study, in a fixed order, each with its own seed (executor-independent)."""
    base_seed = int(np.random.SeedSequence(study.seed).generate_state(1)[0])
    rows: list[dict[str, float]] = []
    names = [p.name for p in study.params]
    if study.mode == "one_at_a_time":
        # one parameter moves at a time; the others keep the preset's value
        for n in names:
            for v in study.values[n]:
                rows.append({n: v})
    elif study.mode == "full_factorial":
        import itertools

        for combo in itertools.product(*(study.values[n] for n in names)):
            rows.append(dict(zip(names, combo)))
    else:
        rng = np.random.default_rng(study.seed)
        draws = {}
        for n in names:
            d = study.distributions[n]
            draws[n] = rng.normal(d.a, d.b, study.samples) if d.kind == "normal" else \
                rng.uniform(d.a, d.b, study.samples)
        rows = [{n: float(draws[n][i]) for n in names} for i in range(study.samples)]
    out = []
    for i, r in enumerate(rows):
        out.append(Case(i, dict(r), int(np.random.SeedSequence([base_seed, i]).generate_state(1)[0])))
    return out
