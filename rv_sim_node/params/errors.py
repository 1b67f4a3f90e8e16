"""The one error type of parameter loading: every problem in a file is collected and reported together."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Problem:
    """One problem in a parameter file: the dotted field path, the offending value and why it is wrong."""

    field: str
    value: object
    reason: str

    def __str__(self) -> str:
        value = self.value
        if isinstance(value, float) and len(repr(value)) > 14:  # a unit conversion's rounding tail: 12 digits
            value = float(f"{value:.12g}")
        return f"{self.field} = {value!r}: {self.reason}"


class ParameterError(ValueError):
    """A parameter file (or dict) failed validation. `problems` lists each problem; str() gives one per line."""

    def __init__(self, source: str, problems: list[Problem]):
        self.source = source
        self.problems = list(problems)
        lines = "\n".join(f"  - {p}" for p in self.problems)
        super().__init__(f"invalid parameters in {source} ({len(self.problems)} problem(s)):\n{lines}")
