"""A small declarative loader: YAML mappings -> frozen dataclasses, with ranges, units and one message per problem.

Fields carry their SI unit in the name (``eccentricity_m``). A file may give the same quantity in a customary unit by
using that unit's suffix instead (``eccentricity_mm: 1.3``, ``pressure_angle_deg: 20``, ``speed_rpm``,
``case_temperature_c: 30``); the loader converts at this edge, so everything inside the code is SI.
"""

from __future__ import annotations

import dataclasses
import math
import types
import typing
from dataclasses import MISSING, dataclass, field
from typing import Any, Literal, get_args, get_origin

from rv_msgs_py.units import ZERO_CELSIUS_K
from rv_sim_node.params.errors import ParameterError, Problem

# SI suffix -> {edge suffix: factor to SI}
EDGE_UNITS: dict[str, dict[str, float]] = {
    "_m": {"_mm": 1e-3, "_um": 1e-6},
    "_rad": {"_deg": math.pi / 180.0, "_arcmin": math.pi / 10800.0, "_arcsec": math.pi / 648000.0},
    "_rad_s": {"_rpm": 2.0 * math.pi / 60.0},
    "_pa": {"_mpa": 1e6, "_gpa": 1e9},
    "_kg_m2": {"_kg_mm2": 1e-6, "_kg_cm2": 1e-4},
    "_n_m": {"_n_mm": 1e3, "_n_um": 1e6},
    "_nm_rad": {"_nm_arcmin": 10800.0 / math.pi, "_nm_deg": 180.0 / math.pi, "_nm_arcsec": 648000.0 / math.pi},
    "_m2_s": {"_mm2_s": 1e-6},  # kinematic viscosity: mm2/s = cSt
    "_k": {"_c": 1.0},  # temperature: degrees Celsius, offset by EDGE_OFFSETS
    # per kelvin (a heat capacity): a kelvin and a degree Celsius are the same step, with no offset. Without this
    # entry the temperature's "_k" above matched, and thermal_capacity_j_per_c: 4200 was read as 4473.15 J/K.
    "_per_k": {"_per_c": 1.0},
}
# edge suffix -> what to add after the factor (SI = edge value * factor + offset)
EDGE_OFFSETS: dict[str, float] = {"_c": ZERO_CELSIUS_K}


def spec(default: Any = MISSING, *, lo: float | None = None, hi: float | None = None, lo_open: bool = False,
         hi_open: bool = False, doc: str = "") -> Any:
    """Declare a field with an allowed range [lo, hi] (open ends if lo_open/hi_open) and a one-line doc."""
    meta = {"lo": lo, "hi": hi, "lo_open": lo_open, "hi_open": hi_open, "doc": doc}
    if default is MISSING:
        return field(metadata=meta)
    if isinstance(default, (list, dict)):
        return field(default_factory=lambda d=default: type(d)(d), metadata=meta)
    return field(default=default, metadata=meta)


def _range_text(meta: dict) -> str:
    lo, hi = meta.get("lo"), meta.get("hi")
    left = "(" if meta.get("lo_open") or lo is None else "["  # an infinite end is never in the range
    right = ")" if meta.get("hi_open") or hi is None else "]"
    return f"{left}{'-inf' if lo is None else _short(lo)}, {'inf' if hi is None else _short(hi)}{right}"


def _short(x: float) -> str:
    """A bound as written (0.0001, 2060.0), or to 12 digits where a unit's conversion left a rounding tail."""
    return str(x) if len(str(x)) <= 12 else f"{x:.12g}"


def _check_range(path: str, value: float, meta: dict, problems: list[Problem], units: str = " (SI units)") -> None:
    lo, hi = meta.get("lo"), meta.get("hi")
    bad = False
    if lo is not None and (value < lo or (meta.get("lo_open") and value == lo)):
        bad = True
    if hi is not None and (value > hi or (meta.get("hi_open") and value == hi)):
        bad = True
    if bad:
        problems.append(Problem(path, value, f"out of range, allowed {_range_text(meta)}{units}"))


def check_range_as_given(path: str, raw: float, value_si: float, meta: dict, problems: list[Problem],
                         factor: float = 1.0, offset: float = 0.0) -> None:
    """_check_range on value_si, the SI value of `raw` as its key gives it (value_si = raw * factor + offset); where
    the key has a unit of its own (_mm, _c, ...) the problem shows `raw` and the range in that unit too."""
    n_before = len(problems)
    _check_range(path, value_si, meta, problems)
    if len(problems) > n_before and (factor != 1.0 or offset != 0.0):
        edge = {k: (meta[k] - offset) / factor if meta.get(k) is not None else None for k in ("lo", "hi")}
        problems[-1] = Problem(path, raw, f"out of range, allowed {_range_text({**meta, **edge})} in the key's unit "
                                          f"({_range_text(meta)} in SI units)")


def range_problems(values: dict[str, object], rules: dict[str, dict]) -> list[Problem]:
    """A Problem for each value given in code (a command line's or a caller's, not a file's) that is not None and is
    not a finite number in its rule's range. A rule is spec metadata (lo, hi, lo_open, hi_open) with an optional
    `note` after the range (its unit, what None means); names carry their unit (``duration_s``, ``input_rpm``)."""
    problems: list[Problem] = []
    for name, value in values.items():
        if value is None:
            continue
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            problems.append(Problem(name, value, "must be a finite number"))
            continue
        meta = rules[name]
        _check_range(name, float(value), meta, problems, units=meta.get("note", ""))
    return problems


def check_fields(obj: Any, source: str) -> None:
    """Check the numeric fields of a dataclass built in code against their specs (range_problems). Raises
    ParameterError naming every bad field."""
    numeric = {f.name: getattr(obj, f.name) for f in dataclasses.fields(obj)
               if isinstance(getattr(obj, f.name), (int, float)) and not isinstance(getattr(obj, f.name), bool)}
    problems = range_problems(numeric, {f.name: dict(f.metadata) for f in dataclasses.fields(obj)})
    if problems:
        raise ParameterError(source, problems)


def _edge_units(name: str) -> tuple[str, dict[str, float]]:
    """(stem, {edge suffix: factor to SI}) of the longest SI suffix of EDGE_UNITS that field `name` ends with, or
    (name, {}): a stiffness's _n_m before a length's _m, so that _n_um reads as N/um, not as um. Only that suffix's
    edges: a shorter one's read a torsional stiffness given as ..._nm_deg or ..._nm_arcsec through the angle's
    _rad, as degrees, not per degree (1000 N.m/deg as 17.5 N.m/rad instead of 57296)."""
    for si_suffix, edges in sorted(EDGE_UNITS.items(), key=lambda item: -len(item[0])):
        if name.endswith(si_suffix):
            return name[: -len(si_suffix)], edges
    return name, {}


def _find_key(name: str, data: dict) -> tuple[str | None, float, float]:
    """Which key of `data` supplies field `name`, and the factor and the offset to SI (SI = value * factor +
    offset)."""
    if name in data:
        return name, 1.0, 0.0
    stem, edges = _edge_units(name)
    for edge_suffix, factor in edges.items():
        if stem + edge_suffix in data:
            return stem + edge_suffix, factor, EDGE_OFFSETS.get(edge_suffix, 0.0)
    return None, 1.0, 0.0


def _convert(path: str, raw: Any, tp: Any, factor: float, meta: dict, problems: list[Problem],
             offset: float = 0.0) -> Any:
    origin = get_origin(tp)
    if origin in (typing.Union, types.UnionType):
        args = [a for a in get_args(tp) if a is not type(None)]
        if raw is None:
            return None
        if len(args) > 1 and all(dataclasses.is_dataclass(a) for a in args):
            # tagged union of dataclasses: the mapping's `type` field picks the member
            tags = {a.TYPE_TAG: a for a in args}
            tag = raw.get("type") if isinstance(raw, dict) else None
            if tag not in tags:
                problems.append(Problem(f"{path}.type", tag, f"must be one of {sorted(tags)}"))
                return None
            return _convert(path, raw, tags[tag], factor, meta, problems)
        return _convert(path, raw, args[0], factor, meta, problems, offset)
    if origin is Literal:
        choices = get_args(tp)
        if raw not in choices:
            problems.append(Problem(path, raw, f"must be one of {list(choices)}"))
            return choices[0]
        return raw
    if origin is list:
        (item_tp,) = get_args(tp)
        if not isinstance(raw, list):
            problems.append(Problem(path, raw, "must be a list"))
            return []
        return [_convert(f"{path}[{i}]", v, item_tp, factor, meta, problems, offset) for i, v in enumerate(raw)]
    if dataclasses.is_dataclass(tp):
        if not isinstance(raw, dict):
            problems.append(Problem(path, raw, "must be a mapping"))
            return None
        return build(tp, raw, path, problems)
    if tp is bool:
        if not isinstance(raw, bool):
            problems.append(Problem(path, raw, "must be true or false"))
            return False
        return raw
    if tp is int:
        if isinstance(raw, bool) or not isinstance(raw, int):
            problems.append(Problem(path, raw, "must be an integer"))
            return 0
        _check_range(path, raw, meta, problems)
        return raw
    if tp is float:
        if isinstance(raw, str):
            # PyYAML (YAML 1.1) reads 1.1e8 (no sign in the exponent) as a string: accept numeric strings
            try:
                raw = float(raw)
            except ValueError:
                pass
        if isinstance(raw, bool) or not isinstance(raw, (int, float)):
            problems.append(Problem(path, raw, "must be a number"))
            return 0.0
        if not math.isfinite(float(raw)):
            problems.append(Problem(path, raw, "must be a finite number"))
            return 0.0
        value = float(raw) * factor + offset
        check_range_as_given(path, raw, value, meta, problems, factor, offset)
        return value
    if tp is str:
        if not isinstance(raw, str):
            problems.append(Problem(path, raw, "must be a string"))
            return ""
        return raw
    raise TypeError(f"schema: unsupported field type {tp!r} at {path}")


def rule_problems(obj: Any, path: str = "") -> list[Problem]:
    """The cross-field rules of a dataclass built or changed in code (a sweep's case, a test's variant): each nested
    dataclass's ``check`` and then its parent's, in the order `build` runs them at load (a parent's only when its
    parts passed)."""
    problems: list[Problem] = []
    for f in dataclasses.fields(obj):
        value = getattr(obj, f.name)
        if dataclasses.is_dataclass(value):
            problems += rule_problems(value, f"{path}.{f.name}" if path else f.name)
    check = getattr(obj, "check", None)
    if check is not None and not problems:
        check(path, problems)
    return problems


def build(cls: type, data: dict, path: str, problems: list[Problem]) -> Any:
    """Build dataclass `cls` from mapping `data`, appending every problem found to `problems`.

    After the fields are read, the dataclass's optional ``check(path, problems)`` runs the cross-field rules, but only
    when its own fields were all valid (so that a rule never trips over a value already reported).
    """
    hints = typing.get_type_hints(cls)
    kwargs: dict[str, Any] = {}
    used: set[str] = set()
    n_before = len(problems)
    for f in dataclasses.fields(cls):
        fpath = f"{path}.{f.name}" if path else f.name
        if f.name == "type" and hasattr(cls, "TYPE_TAG"):
            used.add("type")
            kwargs["type"] = cls.TYPE_TAG
            continue
        key, factor, offset = _find_key(f.name, data)
        if key is None:
            if f.default is MISSING and f.default_factory is MISSING:
                problems.append(Problem(fpath, None, "required field is missing"))
                kwargs[f.name] = None
            continue
        used.add(key)
        kwargs[f.name] = _convert(f"{path}.{key}" if path else key, data[key], hints[f.name], factor,
                                  dict(f.metadata), problems, offset)
    for key in data:
        if key not in used:
            known = ", ".join(f.name for f in dataclasses.fields(cls))
            problems.append(Problem(f"{path}.{key}" if path else key, data[key],
                                    f"unknown field (known: {known})"))
    obj = cls(**kwargs)
    check = getattr(obj, "check", None)
    if check is not None and len(problems) == n_before:
        check(path, problems)
    return obj


# the SI unit a field's name ends with, longest suffix first (a stiffness's _n_m before a length's _m)
SI_UNIT_OF_SUFFIX: dict[str, str] = {
    "_nm_rad": "N.m/rad", "_j_per_k": "J/K", "_kg_m2": "kg.m^2", "_m2_s": "m^2/s", "_rad_s": "rad/s", "_n_m": "N/m",
    "_m_s": "m/s", "_k_w": "K/W", "_nm": "N.m", "_pa": "Pa", "_kg": "kg", "_rad": "rad", "_m": "m", "_k": "K",
    "_hz": "Hz", "_s": "s", "_w": "W", "_kelvin": "K", "_percent": "%", "_mv_per_g": "mV/g",
    "_g_per_sqrt_hz": "g/sqrt(Hz)", "_v": "V", "_g": "g",
}


@dataclass(frozen=True)
class FieldDoc:
    """One field of a parameter file, for the reference of writing one: its dotted path (a section's fields under
    the section's name), the variant of a section that has several (second_stage's `type`), its type, SI unit (or
    "1": a pure number, "count", "text"), the names that give it in a customary unit instead (eccentricity_mm for
    eccentricity_m), whether it is required, its default, its allowed range in SI units and its one-line doc."""

    path: str
    variant: str
    type: str
    unit: str
    customary_names: tuple[str, ...]
    required: bool
    default: Any
    range: str
    doc: str


def _unit_of(name: str, tp: Any) -> str:
    if tp is str or tp == list[str]:
        return "text"
    if tp is int:
        return "count"
    for suffix, unit in sorted(SI_UNIT_OF_SUFFIX.items(), key=lambda item: -len(item[0])):
        if name.endswith(suffix):
            return unit
    return "1"


def _edge_names(name: str) -> tuple[str, ...]:
    """The other names a file may give field `name` under (its customary units), as _find_key accepts them."""
    stem, edges = _edge_units(name)
    return tuple(stem + edge for edge in edges)


def _type_name(tp: Any) -> str:
    args = [a for a in get_args(tp) if a is not type(None)]
    if get_origin(tp) is list:
        return f"list of {args[0].__name__}"
    if get_origin(tp) is Literal:
        return "text"
    if args and (get_origin(tp) is types.UnionType or get_origin(tp) is typing.Union):
        return _type_name(args[0]) if len(args) == 1 else " or ".join(_type_name(a) for a in args)
    return getattr(tp, "__name__", str(tp))


def field_docs(cls: type, path: str = "", variant: str = "") -> list[FieldDoc]:
    """Every field of dataclass `cls` and of its sections, in the file's order: the reference of a parameter file.
    A section that may be one of several dataclasses (a union, told apart by their `type`) lists each one's fields
    under its variant."""
    hints = typing.get_type_hints(cls)
    out: list[FieldDoc] = []
    for f in dataclasses.fields(cls):
        fpath = f"{path}.{f.name}" if path else f.name
        tp = hints[f.name]
        members = [a for a in (get_args(tp) or (tp,)) if dataclasses.is_dataclass(a)]
        if members:  # a section: its fields, under each variant where it has several
            for m in members:
                tag = getattr(m, "TYPE_TAG", "")
                out += field_docs(m, fpath, f"type: {tag}" if len(members) > 1 and tag else variant)
            continue
        if f.name == "type" and hasattr(cls, "TYPE_TAG"):
            out.append(FieldDoc(fpath, variant, "text", "text", (), True, cls.TYPE_TAG, "", f"{cls.TYPE_TAG!r}"))
            continue
        required = f.default is MISSING and f.default_factory is MISSING
        default = None if required else (f.default if f.default is not MISSING else f.default_factory())
        meta = dict(f.metadata)
        numeric = _type_name(tp) in ("float", "int")
        rng = _range_text(meta) if numeric and (meta.get("lo") is not None or meta.get("hi") is not None) else ""
        plain = [a for a in get_args(tp) if a is not type(None)] or [tp]
        out.append(FieldDoc(fpath, variant, _type_name(tp), _unit_of(f.name, plain[0]), _edge_names(f.name),
                            required, default, rng, meta.get("doc", "")))
    return out
