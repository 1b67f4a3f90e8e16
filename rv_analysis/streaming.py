"""Streaming (live) estimators: update(block) as blocks arrive, result() over the last window.

They buffer the blocks of the window and call the batch pipeline (figures.analyze) on them, so a live result is the
batch result on the same data (tested to 1e-9 relative): one implementation, live and offline alike.
"""

from __future__ import annotations

from collections import deque

from rv_analysis.figures import AnalysisReport, ReducerInfo, analyze
from rv_msgs_py.blocks import SampleBlock


class StreamingFigures:
    """The figures over a sliding window of window_s seconds of the newest data."""

    def __init__(self, info: ReducerInfo, window_s: float = 1.0):
        if not window_s > 0:
            raise ValueError(f"window_s must be positive, got {window_s}")
        self.info = info
        self.window_s = float(window_s)
        self.buffers: dict[str, deque[SampleBlock]] = {}

    def update(self, block: SampleBlock) -> None:
        buf = self.buffers.setdefault(block.stream, deque())
        buf.append(block)
        newest = block.t0_s + (block.n - 1) * block.period_s
        while len(buf) > 1 and buf[1].t0_s <= newest - self.window_s:
            buf.popleft()

    def newest_time_s(self) -> float:
        return min(b[-1].t0_s + (b[-1].n - 1) * b[-1].period_s for b in self.buffers.values())

    def window(self) -> tuple[float, float]:
        t1 = self.newest_time_s()
        return t1 - self.window_s, t1

    def result(self) -> AnalysisReport:
        if not self.buffers:
            raise ValueError("no data yet")
        return analyze({k: list(v) for k, v in self.buffers.items()}, self.info, t_range=self.window())
