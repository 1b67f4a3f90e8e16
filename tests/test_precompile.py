"""The cold cache's two-core compile (rv_sim_node.dynamics.precompile): the helper compiles the signature the runs
use, the cache probe never compiles, and a helper that fails leaves the compile to the run."""

from __future__ import annotations

import dataclasses
import inspect
import logging
import os
import select
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from rv_sim_node.dynamics import Simulator, SteadyCase, build_model, kernel, precompile
from rv_sim_node.params import load_reducer
from rv_sim_node.params.reducer import Friction
from rv_sim_node.rig import Rig, load_program


def test_the_helper_compiles_the_one_signature_every_run_uses():
    """Both fidelities, the pins' friction (its own iteration-matrix inverse), a rig's program: every path that
    steps compiles newmark_chunk for STEPPING_SIGNATURE and no other (another would compile again on a cold cache,
    the helper's work lost)."""
    red = load_reducer("seed002_rv")
    with_pin_friction = dataclasses.replace(red, friction=Friction(pin_coefficient=0.05))
    for r, fid in ((red, "torsional"), (red, "bending_torsional"), (with_pin_friction, "torsional")):
        run = Simulator(build_model(r, fid)).run_steady(SteadyCase(1215.0, 412.0, 1e-3))
        assert np.all(np.isfinite(run.q))
    rig = Rig(load_reducer("rv40e_class"), load_program("hysteresis"))
    rig.advance(2e-3)
    names = list(inspect.signature(kernel.newmark_chunk.py_func).parameters)
    assert [n for n, _ in precompile.STEPPING_ARGUMENTS] == names
    assert kernel.newmark_chunk.signatures == [precompile.stepping_types()]
    assert precompile.stepping_loop_ready()  # compiled here: nothing for a helper to do


def probe(env: dict[str, str]) -> str:
    out = subprocess.run([sys.executable, "-c", "from rv_sim_node.dynamics import precompile; "
                          "print('ready', precompile.stepping_loop_ready())"],
                         env=env, capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    return out.stdout.strip()


def test_a_new_process_finds_the_loop_the_runs_cached():
    """The probe looks the loop up where a run's call files it (a version cached under another key would be
    compiled again by the first chunk, and a helper started at every warm start)."""
    test_the_helper_compiles_the_one_signature_every_run_uses()  # the loop is in this cache (compiled or loaded)
    assert probe(dict(os.environ)) == "ready True"


def test_the_cache_probe_on_a_cold_cache_says_so_and_compiles_nothing(tmp_path):
    """A fresh, empty cache: the probe answers False at once, and the cache holds no stepping loop after it (a
    compile would have saved one: numba writes a function's index file when it caches it)."""
    cache = tmp_path / "cache"
    assert probe(dict(os.environ, NUMBA_CACHE_DIR=str(cache))) == "ready False"
    assert not [p for p in cache.rglob("*") if "newmark_chunk" in p.name]


@pytest.fixture
def no_helper_decided(monkeypatch):
    """precompile's module state as in a new process (restored after the test)."""
    monkeypatch.setattr(precompile, "_decided", False)
    monkeypatch.setattr(precompile, "_helper", None)


def test_no_helper_where_the_loop_is_cached_switched_off_or_on_one_cpu(no_helper_decided, monkeypatch):
    precompile.start()  # this process has the loop (the test above, or any run): nothing to compile
    assert precompile._helper is None and precompile._decided
    started = []

    class Recorded:
        def __init__(self, argv: list[str]) -> None:
            started.append(argv)

        def kill(self) -> None:
            pass

    monkeypatch.setattr(precompile, "_Helper", Recorded)
    monkeypatch.setattr(precompile, "stepping_loop_ready", lambda: False)  # as on a cold cache
    for env, cpus in (("0", 4), ("1", 1)):
        monkeypatch.setenv(precompile.SWITCH_ENV, env)
        monkeypatch.setattr(precompile, "_cpus", lambda cpus=cpus: cpus)
        monkeypatch.setattr(precompile, "_decided", False)
        precompile.start()
    assert started == []
    monkeypatch.setenv(precompile.SWITCH_ENV, "1")
    monkeypatch.setattr(precompile, "_cpus", lambda: 2)
    monkeypatch.setattr(precompile, "_decided", False)
    precompile.start()
    precompile.start()  # once per process
    assert started == [precompile.HELPER_ARGV]
    assert precompile.HELPER_ARGV[1:] == ["-m", "rv_sim_node.dynamics.precompile"]


def test_a_helper_that_fails_is_reported_and_the_run_goes_on(no_helper_decided, monkeypatch, caplog):
    failing = precompile._Helper([sys.executable, "-c", "import sys; print('no compiler here', file=sys.stderr); "
                                  "sys.exit(3)"])
    monkeypatch.setattr(precompile, "_helper", failing)
    with caplog.at_level(logging.WARNING, logger=precompile.__name__):
        run = Simulator(build_model(load_reducer("seed002_rv"), "torsional")).run_steady(
            SteadyCase(1215.0, 412.0, 1e-3))
    assert np.all(np.isfinite(run.q)) and precompile._helper is None
    msg = " ".join(r.getMessage() for r in caplog.records)
    assert "failed (exit code 3): compiling it here" in msg and "no compiler here" in msg


def test_a_helper_that_outlasts_its_timeout_is_killed(no_helper_decided, monkeypatch, caplog):
    monkeypatch.setattr(precompile, "HELPER_TIMEOUT_S", 0.5)
    slow = precompile._Helper([sys.executable, "-c", "import time; time.sleep(60)"])
    monkeypatch.setattr(precompile, "_helper", slow)
    with caplog.at_level(logging.WARNING, logger=precompile.__name__):
        precompile.wait()
    assert slow.proc.poll() is not None
    assert "took over 0.5 s: compiling it here" in caplog.text


def test_the_helper_ends_when_the_run_it_compiles_for_is_killed(tmp_path):
    """A run killed outright (no atexit) during a cold compile: its helper stops within seconds instead of compiling
    on for minutes."""
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "cache"))
    run = subprocess.Popen([sys.executable, "-c", "import time; from rv_sim_node.dynamics import precompile; "
                            "h = precompile._Helper(precompile.HELPER_ARGV); print(h.proc.pid, flush=True); "
                            "time.sleep(600)"], env=env, stdout=subprocess.PIPE, text=True)
    try:
        helper_pid = int(run.stdout.readline())
        time.sleep(3.0)  # the helper is importing or compiling
        assert process_state(helper_pid) not in ("gone", "Z")
    finally:
        run.kill()
        run.wait()
    deadline = time.monotonic() + 20.0
    while process_state(helper_pid) not in ("gone", "Z") and time.monotonic() < deadline:
        time.sleep(0.2)
    assert process_state(helper_pid) in ("gone", "Z")


def process_state(pid: int) -> str:
    """The process's state letter from /proc (Z: exited, not yet reaped), or "gone"."""
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (FileNotFoundError, ProcessLookupError):
        return "gone"


def test_helpers_on_one_cache_compile_the_loop_one_at_a_time(tmp_path):
    """While another process holds the cache's compile lock, a helper waits and says so (it would only compile the
    loop a second time); once the lock is free it goes on."""
    import fcntl

    cache = tmp_path / "cache"
    cache.mkdir()
    env = dict(os.environ, NUMBA_CACHE_DIR=str(cache))
    with open(cache / precompile.LOCK_FILE, "a") as held:
        fcntl.flock(held, fcntl.LOCK_EX)
        helper = subprocess.Popen([sys.executable, "-m", "rv_sim_node.dynamics.precompile"], env=env,
                                  stdout=subprocess.PIPE, text=True)
        try:
            assert next_line(helper, 60.0) == "waiting for another process's compile of the stepping loop"
            assert next_line(helper, 2.0) is None  # still waiting
            fcntl.flock(held, fcntl.LOCK_UN)
            assert next_line(helper, 30.0) == "compiling the stepping loop (or loading it from the cache)"
        finally:
            helper.kill()
            helper.wait()


def next_line(proc: subprocess.Popen, timeout_s: float) -> str | None:
    """The process's next line of output within timeout_s, or None."""
    ready, _, _ = select.select([proc.stdout], [], [], timeout_s)
    return proc.stdout.readline().strip() if ready else None
