"""Common parts of every result: the window it covers, a validity flag with its reason, JSON serialization."""

from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import dataclass, field
from typing import TypeVar

import numpy as np

R = TypeVar("R")  # a result dataclass


@dataclass
class Result:
    """Base of the result dataclasses. `units` maps field names to units; arrays serialize as lists."""

    t_start_s: float = math.nan
    t_end_s: float = math.nan
    valid: bool = True
    reason: str = ""
    units: dict[str, str] = field(default_factory=dict)

    def to_dict(self, arrays: bool = False) -> dict:
        out = {}
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            if isinstance(v, np.ndarray):
                if not arrays:
                    continue
                v = v.tolist()
            elif isinstance(v, (np.floating, np.integer)):
                v = v.item()
            elif isinstance(v, Result):
                v = v.to_dict(arrays)
            elif isinstance(v, list) and v and isinstance(v[0], Result):
                v = [x.to_dict(arrays) for x in v]
            elif isinstance(v, list) and v and dataclasses.is_dataclass(v[0]):
                v = [dataclasses.asdict(x) for x in v]
            out[f.name] = v
        return out

    def to_json(self, arrays: bool = False) -> str:
        return dumps_strict(self.to_dict(arrays))


def json_safe(obj: object) -> object:
    """obj for strict JSON (RFC 8259 has no NaN or infinity; jq and JSON.parse reject the NaN that json.dumps writes
    by default): every non-finite float, a figure the analysis has not got, as None (null); numpy scalars and arrays
    and dataclasses as Python values; dicts, lists and tuples converted throughout."""
    if isinstance(obj, dict):
        return {k: json_safe(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [json_safe(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return json_safe(obj.tolist())
    if isinstance(obj, (np.floating, np.integer, np.bool_)):
        obj = obj.item()
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return json_safe(dataclasses.asdict(obj))
    return obj


def dumps_strict(obj: object, **kwargs: object) -> str:
    """json.dumps of json_safe(obj), refusing any NaN left (allow_nan=False)."""
    return json.dumps(json_safe(obj), allow_nan=False, **kwargs)


def invalid(cls: type[R], reason: str, t0: float = math.nan, t1: float = math.nan, **kw: object) -> R:
    """A result of type cls marked invalid, its figures NaN."""
    vals = {}
    for f in dataclasses.fields(cls):
        if f.name in ("t_start_s", "t_end_s", "valid", "reason", "units"):
            continue
        if f.default is not dataclasses.MISSING or f.default_factory is not dataclasses.MISSING:
            continue
        vals[f.name] = math.nan
    vals.update(kw)
    return cls(t_start_s=t0, t_end_s=t1, valid=False, reason=reason, **vals)
