"""Regenerate the sample bags in this folder (no ROS needed: the rig runs in-process and its blocks are written as
the contract's PointCloud2 messages by rv_rig.bag). Each bag is under 5 MB.

    python bags/make_samples.py [--out DIR]

A test regenerates them into a temporary folder and compares the samples with the committed bags', so that a change
of the model or the sensors that moves them cannot leave stale samples behind.
"""

from __future__ import annotations

import argparse
import shutil
from pathlib import Path

from rv_msgs_py.contract import BLOCK_STREAMS, DEFAULT_NAMESPACE, block_topic
from rv_rig.bag import Rosbag2Writer, block_to_cdr
from rv_sim_node.params import load_reducer
from rv_sim_node.rig import Rig, load_program
from rv_sim_node.rig.program import parse_program

HERE = Path(__file__).resolve().parent


def write(folder: Path, name: str, preset: str, program, streams=BLOCK_STREAMS) -> Path:
    out = folder / name
    if out.exists():
        shutil.rmtree(out)
    red = load_reducer(preset)
    rig = Rig(red, program)
    w = Rosbag2Writer(out, context={"preset": preset, "program": program.name,
                                    "program_steps": [s.describe() for s in program.steps], "seed": 0,
                                    "generator": "bags/make_samples.py"})
    w.add_block_topics(streams)
    for blocks in rig.blocks(block_s=0.01):
        for b in blocks:
            if b.stream in streams:
                t_last_ns = int(round((b.t0_s + b.period_s * (b.n - 1)) * 1e9))
                w.write(block_topic(DEFAULT_NAMESPACE, b.stream), t_last_ns, block_to_cdr(w.store, b))
    w.close()
    size = sum(f.stat().st_size for f in out.iterdir())
    print(f"{out.name}: {size / 2 ** 20:.2f} MB")
    return out


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", type=Path, default=HERE, help="the folder to write them into (default: this one)")
    folder = ap.parse_args(argv).out
    write(folder, "seed002_run", "seed002_rv", load_program("seed002_run"))
    one_cycle = parse_program({"name": "hysteresis_1cycle", "description": "clamped input, one +-rated cycle at "
                               "100 %/s", "steps": [{"lock_input": {}}, {"torque_cycle": {
                                   "amplitude_percent_rated": 100, "cycles": 1, "rate_percent_per_s": 100}}]},
                              "make_samples")
    write(folder, "rv40e_hysteresis", "rv40e_class", one_cycle, streams=("encoders", "torque", "temperature"))


if __name__ == "__main__":
    main()
