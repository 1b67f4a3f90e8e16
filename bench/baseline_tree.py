"""A git revision checked out into a temporary worktree, for the benches that measure a baseline beside the working
tree in the same run (bench_compile.py, bench_step_parts.py, bench_rig.py), and a bench's measurement run in a process
that imports the package from either tree."""

from __future__ import annotations

import contextlib
import json
import os
import subprocess
import sys
import tempfile
from collections.abc import Iterator
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent


@contextlib.contextmanager
def baseline_tree(ref: str, bench: str) -> Iterator[Path]:
    """Yield the path of a detached worktree of `ref` (removed afterwards). A revision git cannot check out ends the
    bench with one line naming it, and exit code 2."""
    with tempfile.TemporaryDirectory(prefix="rv-rig-baseline-") as tmp:
        tree = Path(tmp) / "tree"
        added = subprocess.run(["git", "-C", str(REPO), "worktree", "add", "--detach", str(tree), ref],
                               capture_output=True, text=True)
        if added.returncode != 0:
            print(f"{bench}: cannot check out --baseline {ref!r}: {added.stderr.strip()}", file=sys.stderr)
            sys.exit(2)
        try:
            yield tree
        finally:
            subprocess.run(["git", "-C", str(REPO), "worktree", "remove", "--force", str(tree)], capture_output=True)


def run_json(script: Path, args: list[str], source: Path, env: dict) -> dict:
    """`script args` (a bench printing JSON) in a new process importing the package at `source` (this tree or a
    baseline's), with environment env; its JSON. A failed run raises RuntimeError with the end of its stderr."""
    out = subprocess.run([sys.executable, str(script), *args], env=env | {"PYTHONPATH": str(source)},
                         cwd=tempfile.gettempdir(), capture_output=True, text=True, timeout=3600)
    if out.returncode != 0:
        raise RuntimeError(f"the measurement at {source} failed (exit {out.returncode}):\n{out.stderr[-3000:]}")
    return json.loads(out.stdout)


def alternate(script: Path, ref: str, rounds: int, warm_args: list[str], args: list[str]) -> dict[str, list[dict]]:
    """`script args` in this tree and in a worktree of `ref`, by turns, `rounds` processes each, after one run of
    `script warm_args` on each side (the baseline's kernel compiles into a temporary NUMBA_CACHE_DIR first); each
    side's JSON results, keyed "this tree" and "baseline REF"."""
    sides: dict[str, list[dict]] = {"this tree": [], f"baseline {ref}": []}
    with baseline_tree(ref, script.stem) as base, tempfile.TemporaryDirectory(prefix="rv-rig-numba-") as cache:
        envs = {"this tree": (REPO, dict(os.environ)),
                f"baseline {ref}": (base, dict(os.environ) | {"NUMBA_CACHE_DIR": cache})}
        for label, (source, env) in envs.items():
            print(f"{label}: loading or compiling its kernel (a cold compile takes 1-3 min) ...", file=sys.stderr,
                  flush=True)
            run_json(script, warm_args, source, env)
        for k in range(rounds):
            for label, (source, env) in envs.items():
                print(f"round {k + 1}/{rounds}: {label} ...", file=sys.stderr, flush=True)
                sides[label].append(run_json(script, args, source, env))
    return sides
