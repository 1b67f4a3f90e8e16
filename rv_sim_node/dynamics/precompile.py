"""The cold cache's compile on two cores: the stepping loop in a helper process while this one does the set-up.

On a cold numba cache (a new install, or any edit of kernel.py) the first run compiles two independent sets of
functions: the set-up's (the element forces' called copy, the iteration matrix, the rank and phase vectors: the
modes, the static equilibrium and the Stepper need them) and the stepping loop, `kernel.newmark_chunk`, with the
element forces inlined into it. One process compiles them one after the other; the loop alone is two thirds of the
time. Here a helper process compiles the loop for its one signature (STEPPING_SIGNATURE) into the shared cache
while this process compiles the set-up, and the first chunk waits for the helper and loads the loop from the cache.
On a fresh cache (2026-12-25, bench/bench_compile.py --baseline 778e9b0, the two sides one after the other):
seed002_rv torsional to its first step 127.7 s against 205.5 s in one process, to a warm rig (both fidelities, a
run's forces and element outputs, the sensors) 136.1 s against 211.7 s.

One helper per process (module state, as numba's compiled code is the process's): `start()` is called where a run
is set up (Rig, Simulator, Stepper) and does nothing when the loop is in the cache already (it then loads it, which
the first chunk would have done), on a single CPU, where RV_RIG_BACKGROUND_COMPILE=0, or when the helper was started
before; `wait()` before the first chunk. Should the helper fail, or outlast HELPER_TIMEOUT_S, the chunk compiles the
loop itself, as without a helper. Helpers started at once on one cache (a sweep's workers on a new install) compile
the loop once: each takes a lock file in the cache first (LOCK_FILE), and the later ones then load it.

    python -m rv_sim_node.dynamics.precompile   # the helper: compiles the stepping loop into the cache
"""

from __future__ import annotations

import atexit
import contextlib
import logging
import os
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Iterator

from numba.core import event, sigutils

from rv_sim_node.dynamics import kernel

LOG = logging.getLogger(__name__)

SWITCH_ENV = "RV_RIG_BACKGROUND_COMPILE"  # "0": no helper (the first chunk compiles the loop in this process)
PARENT_ENV = "RV_RIG_COMPILE_FOR_PID"  # the helper's: the process it compiles for (it ends when that one has gone)
HELPER_TIMEOUT_S = 1800.0
LOCK_FILE = "rv-rig-stepping-loop.lock"  # in the numba cache: one helper compiles the loop at a time (see main)
HELPER_ARGV = [sys.executable, "-m", __name__]

# kernel.newmark_chunk's arguments and the types every caller passes (integrator.Stepper.advance), in numba's
# signature syntax: [::1] contiguous (C order; [::1, :] Fortran order, the iteration matrix's inverse). numba
# compiles and caches one machine-code version per signature, so this must be the one the runs use:
# tests/test_precompile.py checks it against what they compile.
STEPPING_ARGUMENTS: tuple[tuple[str, str], ...] = (
    ("q", "float64[::1]"), ("v", "float64[::1]"), ("a", "float64[::1]"), ("h", "float64"), ("n_steps", "int64"),
    ("free", "int64[::1]"), ("s_inv", "float64[::1, :]"), ("mass", "float64[::1]"), ("held", "int64[::1]"),
    ("held_q", "float64[:, ::1]"), ("held_v", "float64[:, ::1]"), ("held_a", "float64[:, ::1]"),
    ("ext", "float64[:, ::1]"), ("tol_q", "float64"), ("max_iter", "int64"), ("refresh_every", "int64"),
    ("refresh_state", "int64[::1]"), ("spin", "int64[::1]"), ("spin_every", "int64"),
    ("s_inv_base", "float64[:, ::1]"), ("spin_base", "float64[:, ::1]"), ("fd_step", "float64[::1]"),
    ("ctrl", "float64[::1]"), ("ctrl_sp", "float64[:, ::1]"), ("record_every", "int64"),
    ("rec_q", "float64[:, ::1]"), ("rec_v", "float64[:, ::1]"), ("rec_a", "float64[:, ::1]"),
    ("rec_u", "float64[:, ::1]"), ("ref_brg_f", "float64[:, ::1]"),
    ("spr_i", "int64[:, ::1]"), ("spr_f", "float64[:, ::1]"), ("pt_t", "int64[:, ::1]"), ("pt_n", "int64[::1]"),
    ("pt_dof", "int64[:, ::1]"), ("pt_rf", "float64[:, :, ::1]"), ("brg_i", "int64[:, ::1]"),
    ("brg_f", "float64[:, ::1]"), ("mesh_i", "int64[:, ::1]"), ("mesh_f", "float64[:, ::1]"),
    ("ring_i", "int64[:, ::1]"), ("ring_f", "float64[:, ::1]"), ("ring_pins", "float64[:, ::1]"),
    ("ring_cs", "float64[:, :, ::1]"), ("ring_tab", "float64[:, :, ::1]"), ("angle_dofs", "int64[::1]"),
)
STEPPING_SIGNATURE = "(" + ", ".join(t for _, t in STEPPING_ARGUMENTS) + ")"


def stepping_types() -> tuple:
    """STEPPING_SIGNATURE as the tuple of numba types a call with such arguments is typed as. numba's cache files
    its machine code under the signature it was compiled for, as given: compiled for the string, the loop would be
    filed where a call (typed as this tuple) never looks (tried: the first chunk then compiled newmark_chunk again,
    8 s, its callee _newmark_steps found)."""
    args, _ = sigutils.normalize_signature(STEPPING_SIGNATURE)
    return tuple(args)


class _NotCached(Exception):
    """Raised from numba's compile event to stop a compile that the cache could not spare."""


class _StopCompiling(event.Listener):
    def __init__(self, dispatcher: object) -> None:
        self.dispatcher = dispatcher

    def on_start(self, e: event.Event) -> None:
        if e.data.get("dispatcher") is self.dispatcher:
            raise _NotCached

    def on_end(self, e: event.Event) -> None:
        pass


def stepping_loop_ready() -> bool:
    """Whether this process has the stepping loop for STEPPING_SIGNATURE, compiled or loaded from the cache (which
    this loads it from if it can). It never compiles it: numba's compile event for the loop, which follows a miss in
    the cache, is stopped. True also where numba's JIT is off (nothing to compile)."""
    chunk = kernel.newmark_chunk
    if not hasattr(chunk, "compile"):  # NUMBA_DISABLE_JIT=1: a plain Python function
        return True
    with event.install_listener("numba:compile", _StopCompiling(chunk)):
        try:
            chunk.compile(stepping_types())
        except _NotCached:
            return False
    return True


def _cpus() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        return os.cpu_count() or 1


class _Helper:
    """The helper process, its output in a temporary file (a pipe nobody reads could fill and stall it)."""

    def __init__(self, argv: list[str]) -> None:
        self.err = tempfile.TemporaryFile(mode="w+")
        env = dict(os.environ, **{SWITCH_ENV: "0", PARENT_ENV: str(os.getpid())})
        self.proc = subprocess.Popen(argv, env=env, stdin=subprocess.DEVNULL,
                                     stdout=subprocess.DEVNULL, stderr=self.err)
        self.started = time.monotonic()

    def wait(self) -> None:
        try:
            rc = self.proc.wait(timeout=max(0.0, HELPER_TIMEOUT_S - (time.monotonic() - self.started)))
        except subprocess.TimeoutExpired:
            self.kill()
            LOG.warning("the stepping loop's compile in a helper process took over %g s: compiling it here",
                        HELPER_TIMEOUT_S)
            return
        if rc != 0:
            self.err.seek(0)
            LOG.warning("the stepping loop's compile in a helper process failed (exit code %d): compiling it here. "
                        "Its last output: %s", rc, self.err.read()[-2000:])

    def kill(self) -> None:
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait()


_helper: _Helper | None = None
_decided = False


def start() -> None:
    """Start the helper if this process will need the stepping loop compiled and has a second CPU for it (see the
    module's docstring). Called where a run is set up; only the first call does anything."""
    global _helper, _decided
    if _decided:
        return
    _decided = True
    if os.environ.get(SWITCH_ENV, "1") == "0" or _cpus() < 2 or stepping_loop_ready():
        return
    _helper = _Helper(HELPER_ARGV)
    atexit.register(_helper.kill)  # a run that ends (or fails) during the compile leaves no process behind


def wait() -> None:
    """Before the first chunk: wait for the helper, if one runs, so that the chunk loads the loop from the cache."""
    global _helper
    if _helper is not None:
        helper, _helper = _helper, None
        helper.wait()


def _exit_with_parent(parent_pid: int, poll_s: float = 1.0) -> None:
    """End this process once its parent has gone (killed outright, its atexit never ran): no compile outlives the
    run it was for."""
    while True:
        time.sleep(poll_s)
        if os.getppid() != parent_pid:
            os._exit(1)


@contextlib.contextmanager
def _one_compile_per_cache() -> Iterator[None]:
    """Held while the loop compiles: an exclusive lock on a file in the numba cache, so that helpers started at
    once on one cold cache (a sweep's workers, two runs) compile the loop once; the others wait, then load it. Where
    the lock cannot be taken (no fcntl, an unwritable cache), each compiles, as without it."""
    try:
        import fcntl

        directory = os.environ["NUMBA_CACHE_DIR"]  # set on rv_sim_node's import unless given
        os.makedirs(directory, exist_ok=True)
        lock = open(os.path.join(directory, LOCK_FILE), "a")
    except (ImportError, KeyError, OSError):
        yield
        return
    with lock:
        try:
            fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            print("waiting for another process's compile of the stepping loop", flush=True)
            fcntl.flock(lock, fcntl.LOCK_EX)
        yield  # the lock goes with the file's closing


def main() -> int:
    parent = os.environ.get(PARENT_ENV)
    if parent:
        threading.Thread(target=_exit_with_parent, args=(int(parent),), daemon=True).start()
    with _one_compile_per_cache():
        print("compiling the stepping loop (or loading it from the cache)", flush=True)
        t0 = time.perf_counter()
        kernel.newmark_chunk.compile(stepping_types())
    print(f"stepping loop ready in {time.perf_counter() - t0:.1f} s", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
