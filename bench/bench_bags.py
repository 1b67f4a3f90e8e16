"""Bag benchmark: record throughput of rv-rig's writer (zstd chunks, QoS and context metadata) against the rosbags
writer alone on the same serialized messages, and offline analysis throughput (hours of rig data per minute).

    python bench/bench_bags.py [--seconds 20]
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

from rv_analysis.bagreader import blocks_from_bag
from rv_analysis.figures import analyze
from rv_msgs_py.contract import BLOCK_STREAMS, DEFAULT_NAMESPACE, block_topic
from rv_rig.bag import BLOCK_MSGTYPE, Rosbag2Writer, block_to_cdr
from rv_rig.reducer_info import reducer_info
from rv_sim_node.params import load_reducer
from rv_sim_node.rig import Rig


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seconds", type=float, default=20.0, help="seconds of rig data to record (default 20)")
    args = ap.parse_args(argv)
    if not 0.2 <= args.seconds <= 3600:  # TE needs 0.1 s of steady load after the load's first settling
        ap.error(f"--seconds {args.seconds}: must be 0.2-3600")
    red = load_reducer("seed002_rv")
    rig = Rig(red)
    rig.command(input_speed_rpm=1215, load_torque_nm=412)
    msgs = []
    made = set()
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_JAZZY)
    while rig.t < args.seconds:
        for b in rig.advance(0.01):
            made.add(b.stream)
            msgs.append((block_topic(DEFAULT_NAMESPACE, b.stream), int(b.t0_s * 1e9) + 1, block_to_cdr(store, b)))
    # every stream the rig made (the case thermometer's since 12-24), each under its contract topic
    streams = [s for s in BLOCK_STREAMS if s in made]
    mb = sum(len(m[2]) for m in msgs) / 2 ** 20
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        w = Rosbag2Writer(Path(tmp) / "ours", context={"bench": "bags"})
        w.add_block_topics(streams)
        for topic, t, data in msgs:
            w.write(topic, t, data)
        w.close()
        ours = time.perf_counter() - t0
        from rosbags.rosbag2 import StoragePlugin, Writer

        t0 = time.perf_counter()
        with Writer(Path(tmp) / "rosbags", version=9, storage_plugin=StoragePlugin.MCAP) as rw:
            conns = {block_topic(DEFAULT_NAMESPACE, s): rw.add_connection(block_topic(DEFAULT_NAMESPACE, s),
                                                                         BLOCK_MSGTYPE, typestore=store)
                     for s in streams}
            for topic, t, data in msgs:
                rw.write(conns[topic], t, data)
        theirs = time.perf_counter() - t0
        size_ours = sum(f.stat().st_size for f in (Path(tmp) / "ours").glob("*.mcap")) / 2 ** 20
        size_theirs = sum(f.stat().st_size for f in (Path(tmp) / "rosbags").glob("*.mcap")) / 2 ** 20
        print(f"record {len(msgs)} block messages ({mb:.1f} MB, {args.seconds:g} s of rig data; streams "
              f"{', '.join(streams)}):")
        print(f"  rv-rig writer (zstd): {len(msgs) / ours:9.0f} msg/s, {mb / ours:7.1f} MB/s, file {size_ours:.1f} MB")
        print(f"  rosbags writer alone: {len(msgs) / theirs:9.0f} msg/s, {mb / theirs:7.1f} MB/s, file "
              f"{size_theirs:.1f} MB")
        t0 = time.perf_counter()
        st = blocks_from_bag(Path(tmp) / "ours")
        rep = analyze(st, reducer_info(red))
        wall = time.perf_counter() - t0
        if rep.te is None or not set(st) >= set(streams):
            raise SystemExit(f"bench_bags: the bag did not read back whole (streams {sorted(st)}, TE {rep.te})")
        print(f"offline analysis (read + every figure): {args.seconds:g} s of data in {wall:.2f} s = "
              f"{args.seconds / wall * 60 / 3600:.2f} hours of rig data per minute")


if __name__ == "__main__":
    main()
