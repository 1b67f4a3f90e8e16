"""Helpers for the integration tests: nodes in separate processes over real DDS, localhost only."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

from rv_rig.run import _params


def start(module: str, env: dict, **params) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", module, *_params(**params)], env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True)


def stop(proc: subprocess.Popen, timeout: float = 20.0) -> str:
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
    try:
        out, _ = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        proc.kill()
        out, _ = proc.communicate()
    return out or ""


def wait(proc: subprocess.Popen, timeout: float) -> str:
    try:
        out, _ = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        proc.kill()
        out, _ = proc.communicate()
        raise AssertionError(f"process did not end in {timeout} s:\n{out}")
    return out or ""


def run_rig(env: dict, tmp: Path, program: str, pacing: str = "realtime", record: bool = True, extra_sim=None,
            timeout: float = 180.0, analysis_params=None) -> dict:
    """Recorder + analysis + sim (waits for both, exits when done). Returns the analysis summary and outputs."""
    summary = tmp / f"analysis_{pacing}.json"
    procs = {}
    if record:
        procs["recorder"] = start("rv_rig.recorder", env, output=str(tmp / f"bag_{pacing}"))
    procs["analysis"] = start("rv_analysis.node", env, summary_file=str(summary), use_sim_time=(pacing == "fast"),
                              **(analysis_params or {}))
    sim = start("rv_sim_node.node", env, program=program, pacing=pacing, exit_when_done=True,
                wait_for_subscribers=len(procs), **(extra_sim or {}))
    try:
        sim_out = wait(sim, timeout)
        time.sleep(1.0)
    finally:  # never leave nodes running behind a failed test
        outs = {k: stop(p) for k, p in procs.items()}
    outs["sim"] = sim_out
    assert sim.returncode == 0, sim_out
    data = json.loads(summary.read_text())
    data["outputs"] = outs
    data["bag"] = tmp / f"bag_{pacing}"
    return data
