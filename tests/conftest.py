"""Test fixtures. Any test that starts rclpy must use the `ros_env` fixture: it pins DDS discovery to localhost and
a test-chosen domain (the network rule); the physics tests here import no rclpy.

The kernel bounds test (test_kernel_bounds.py) compiles the kernel a second time, bounds-checked, for 1-2 minutes on
a cold cache (its helpers compiled as calls, not inlined: kernel.FORCE_INLINE). It starts as a background process
once collection has chosen it, so that the compile runs on this machine's second core beside the rest of the suite;
its test then waits for it and judges its output. Tests that need the host's timing (every rclpy test, through
`ros_env`) wait for it to end first, so that it never competes with a realtime node."""

from __future__ import annotations

import os
import random
import subprocess
import sys
import tempfile
from pathlib import Path

import pytest

HERE = Path(__file__).resolve().parent
BOUNDS_CASES = HERE / "kernel_bounds_cases.py"
BOUNDS_TIMEOUT_S = 1800.0


class BackgroundRun:
    """A script run in a subprocess whose output goes to temporary files (never a pipe nobody reads)."""

    def __init__(self, argv: list[str], env: dict[str, str]) -> None:
        self._out = tempfile.TemporaryFile(mode="w+")
        self._err = tempfile.TemporaryFile(mode="w+")
        self.proc = subprocess.Popen(argv, env=env, stdout=self._out, stderr=self._err, text=True)

    def wait(self, timeout_s: float = BOUNDS_TIMEOUT_S) -> tuple[int, str, str]:
        """Exit code, stdout, stderr once it has ended (killed after timeout_s: subprocess.TimeoutExpired)."""
        try:
            rc = self.proc.wait(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            self.kill()
            raise
        self._out.seek(0)
        self._err.seek(0)
        return rc, self._out.read(), self._err.read()

    def kill(self) -> None:
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait()


BOUNDS_RUN = pytest.StashKey[BackgroundRun]()


def start_bounds_run() -> BackgroundRun:
    """kernel_bounds_cases.py with numba's bounds checking on, in a cache of its own (never shared with the
    unchecked build): .numba_boundscheck/ beside the project (gitignored)."""
    env = dict(os.environ, NUMBA_BOUNDSCHECK="1", NUMBA_CACHE_DIR=str(HERE.parent / ".numba_boundscheck"))
    return BackgroundRun([sys.executable, str(BOUNDS_CASES)], env)


def pytest_collection_finish(session: pytest.Session) -> None:
    if session.config.option.collectonly:
        return
    if any(Path(str(item.path)).name == "test_kernel_bounds.py" for item in session.items):
        session.config.stash[BOUNDS_RUN] = start_bounds_run()


def pytest_unconfigure(config: pytest.Config) -> None:
    run = config.stash.get(BOUNDS_RUN, None)
    if run is not None:
        run.kill()


@pytest.fixture(scope="session")
def kernel_bounds_run(request: pytest.FixtureRequest) -> tuple[int, str, str]:
    """The bounds-checked run's exit code, stdout and stderr: the background run started at collection, or one run
    now where there is none."""
    run = request.config.stash.get(BOUNDS_RUN, None)
    return (run if run is not None else start_bounds_run()).wait()


@pytest.fixture
def ros_env(monkeypatch, request: pytest.FixtureRequest):
    run = request.config.stash.get(BOUNDS_RUN, None)
    if run is not None:  # a realtime node must not share the host with the background compile
        run.proc.wait(timeout=BOUNDS_TIMEOUT_S)
    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    monkeypatch.setenv("ROS_DOMAIN_ID", str(random.Random(os.getpid()).randint(100, 200)))
    return dict(os.environ)


@pytest.fixture(scope="session")
def seed002():
    from rv_sim_node.params import load_reducer
    return load_reducer("seed002_rv")
