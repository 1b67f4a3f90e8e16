"""The benchmark scripts under bench/ are not run by the suite (their figures are the host's), but they must not rot:
each one's --help parses, and the bag benchmark, whose writer's topics are the contract's, records and reads back a
short run of every stream the rig makes (it once listed three streams by hand and failed on the fourth, the case
thermometer's)."""

from __future__ import annotations

import re
import runpy
import subprocess
import sys
from pathlib import Path

import pytest

from rv_msgs_py.contract import BLOCK_STREAMS

BENCH = Path(__file__).resolve().parent.parent / "bench"
SCRIPTS = sorted(p for p in BENCH.glob("bench_*.py"))


def test_the_bench_folder_holds_the_benchmarks_the_readme_names():
    readme = (BENCH.parent / "README.md").read_text(encoding="utf-8")
    named = set(re.findall(r"bench/(bench_\w+)\.py", readme))
    assert named and named <= {p.stem for p in SCRIPTS}, named - {p.stem for p in SCRIPTS}


@pytest.mark.parametrize("script", SCRIPTS, ids=lambda p: p.stem)
def test_each_benchmark_s_help_parses(script, monkeypatch, capsys):
    monkeypatch.syspath_prepend(str(BENCH))  # as `python bench/x.py` puts its folder first (baseline_tree)
    monkeypatch.setattr(sys, "argv", [str(script), "--help"])
    with pytest.raises(SystemExit) as stop:
        runpy.run_path(str(script), run_name="__main__")
    assert stop.value.code in (0, None)
    assert "usage:" in capsys.readouterr().out


def test_bench_bags_records_every_stream_and_reads_the_bag_back():
    proc = subprocess.run([sys.executable, str(BENCH / "bench_bags.py"), "--seconds", "0.3"], capture_output=True,
                          text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    out = proc.stdout
    assert f"streams {', '.join(BLOCK_STREAMS)}" in out
    rates = [float(x) for x in re.findall(r"(\d+) msg/s", out)]
    assert len(rates) == 2 and min(rates) > 0
    assert re.search(r"offline analysis \(read \+ every figure\): 0\.3 s of data in \d+\.\d+ s", out)


def test_bench_bags_refuses_a_run_too_short_for_a_te():
    proc = subprocess.run([sys.executable, str(BENCH / "bench_bags.py"), "--seconds", "0.05"], capture_output=True,
                          text=True, timeout=60)
    assert proc.returncode == 2 and "--seconds 0.05: must be 0.2-3600" in proc.stderr
