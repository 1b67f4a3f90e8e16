"""Offline analysis of rosbag2 bags: a bag of the contract's blocks reads back exactly; bad files give clear errors."""

import math
from pathlib import Path

import numpy as np
import pytest

from rv_analysis.bagreader import BagError, blocks_from_bag
from rv_msgs_py.contract import BLOCK_STREAMS
from rv_sim_node.params import load_reducer
from rv_sim_node.rig import Rig, load_program


def _write_bag(path, blocks, storage="MCAP", namespace="/rv"):
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    from rv_rig.bag import block_to_cdr

    store = get_typestore(Stores.ROS2_JAZZY)
    with Writer(path, version=9, storage_plugin=getattr(StoragePlugin, storage)) as w:  # an independent writer
        conns = {}
        for b in blocks:
            if b.stream not in conns:
                conns[b.stream] = w.add_connection(f"{namespace}/blocks/{b.stream}",
                                                   "sensor_msgs/msg/PointCloud2", typestore=store)
            w.write(conns[b.stream], int(b.t0_s * 1e9), block_to_cdr(store, b))


def _write_rv_rig_bag(path, blocks, **writer_kwargs):
    """The blocks through rv-rig's own writer (the recorder's), with the contract's block QoS offers."""
    from rv_rig.bag import Rosbag2Writer, block_to_cdr

    w = Rosbag2Writer(path, **writer_kwargs)
    w.add_block_topics()
    for b in blocks:
        w.write(f"/rv/blocks/{b.stream}", int(b.t0_s * 1e9) + 1, block_to_cdr(w.store, b))
    w.close()


@pytest.fixture(scope="module")
def rig_blocks():
    rig = Rig(load_reducer("seed002_rv"), load_program("seed002_run"))
    out = []
    for bl in rig.blocks(block_s=0.01, duration_s=0.2):
        out += bl
    return out


@pytest.mark.parametrize("storage", ["MCAP", "SQLITE3"])
def test_bag_of_blocks_reads_back_exactly(tmp_path, rig_blocks, storage):
    _write_bag(tmp_path / "bag", rig_blocks, storage)
    assert any((tmp_path / "bag").glob("*.db3" if storage == "SQLITE3" else "*.mcap"))
    got = blocks_from_bag(tmp_path / "bag")
    for stream in BLOCK_STREAMS:  # the thermometer's blocks hold one sample each
        ref = [b for b in rig_blocks if b.stream == stream]
        assert len(got[stream]) == len(ref)
        for a, b in zip(got[stream], ref):
            assert a.seq0 == b.seq0 and a.channels == b.channels and np.array_equal(a.data, b.data)
            # a block of one sample carries no period (NaN: its stream gives it one, signals.assemble)
            assert (a.period_s == pytest.approx(b.period_s, rel=1e-12) if b.n > 1 else math.isnan(a.period_s))
            assert a.t0_s == pytest.approx(b.t0_s, abs=1e-9)


def test_a_bag_under_another_namespace_is_read_under_it(tmp_path, rig_blocks, capsys):
    """`rv-rig run --namespace /rig2` records /rig2/blocks/*: analyze and compare looked for /rv/blocks/* only and
    refused the bag. The reader now takes the one namespace the block topics are under, or the one it is told."""
    from rv_rig.cli import main

    _write_bag(tmp_path / "rig2", rig_blocks, namespace="/rig2")
    got = blocks_from_bag(tmp_path / "rig2")
    assert {k: len(v) for k, v in got.items()} == {"encoders": 20, "torque": 20, "accel": 20, "temperature": 3}
    assert blocks_from_bag(tmp_path / "rig2", "rig2/").keys() == got.keys()
    with pytest.raises(BagError, match="none of the block topics"):
        blocks_from_bag(tmp_path / "rig2", "/rv")
    _write_bag(tmp_path / "root", rig_blocks, namespace="")
    assert len(blocks_from_bag(tmp_path / "root")["encoders"]) == 20
    assert main(["analyze", str(tmp_path / "rig2"), "--preset", "seed002_rv", "--json"]) == 0
    assert '"samples": 2001' in capsys.readouterr().out
    # two rigs' blocks in one bag: it must be told which
    from rosbags.rosbag2 import Writer
    from rosbags.typesys import Stores, get_typestore

    from rv_rig.bag import block_to_cdr

    store = get_typestore(Stores.ROS2_JAZZY)
    with Writer(tmp_path / "two", version=9) as w:
        for ns in ("/rig1", "/rig2"):
            c = w.add_connection(f"{ns}/blocks/encoders", "sensor_msgs/msg/PointCloud2", typestore=store)
            w.write(c, 1, block_to_cdr(store, rig_blocks[0]))
    with pytest.raises(BagError, match=r"several namespaces \(/rig1, /rig2\)"):
        blocks_from_bag(tmp_path / "two")
    assert len(blocks_from_bag(tmp_path / "two", "/rig1")["encoders"]) == 1
    assert main(["analyze", str(tmp_path / "two"), "--preset", "seed002_rv"]) == 2
    assert "--namespace" in capsys.readouterr().err


def test_bad_bags_give_clear_errors(tmp_path, rig_blocks):
    with pytest.raises(BagError, match="no such file"):
        blocks_from_bag(tmp_path / "missing")
    junk = tmp_path / "junk.mcap"
    junk.write_bytes(b"not an mcap file at all")
    with pytest.raises(BagError, match="not a readable rosbag2 bag"):
        blocks_from_bag(junk)
    _write_bag(tmp_path / "good", rig_blocks)
    mcap = next((tmp_path / "good").glob("*.mcap"))
    data = mcap.read_bytes()
    trunc = tmp_path / "trunc.mcap"
    trunc.write_bytes(data[: len(data) // 2])
    with pytest.raises(BagError):
        blocks_from_bag(trunc)


def test_foreign_bag_without_block_topics(tmp_path):
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_JAZZY)
    with Writer(tmp_path / "foreign", version=9, storage_plugin=StoragePlugin.MCAP) as w:
        c = w.add_connection("/chatter", "std_msgs/msg/String", typestore=store)
        w.write(c, 1, store.serialize_cdr(store.types["std_msgs/msg/String"](data="hi"), "std_msgs/msg/String"))
    with pytest.raises(BagError, match="none of the block topics"):
        blocks_from_bag(tmp_path / "foreign")


def test_sample_bags_in_bags_folder():
    from pathlib import Path

    from rv_analysis.figures import ReducerInfo, analyze

    assert Path("bags/seed002_run/metadata.yaml").exists() and Path("bags/rv40e_hysteresis/metadata.yaml").exists()
    for d in Path("bags").iterdir():
        if d.is_dir():
            assert sum(f.stat().st_size for f in d.iterdir()) < 5 * 2 ** 20
    h = analyze(blocks_from_bag("bags/rv40e_hysteresis"), ReducerInfo(81.0, 412.0)).hysteresis
    assert 100 <= h.rigidity_nm_per_arcmin <= 130 and 0.3 <= h.lost_motion_arcmin <= 0.6
    st = blocks_from_bag("bags/seed002_run")
    first = min(v[0].t0_s for v in st.values())
    rep = analyze(st, ReducerInfo(81.0, 412.0, (16, 32, 40, 39)), t_range=(first + 0.2, first + 0.8))
    assert {p.label for p in rep.te.peaks} >= {"first_stage_mesh_hz"}


def test_the_sample_bags_are_what_their_script_makes_of_the_code_today(tmp_path):
    """bags/make_samples.py regenerated into a temporary folder gives the committed bags' samples, stream by stream,
    and their context (its host and start time aside): a change of the model, the sensors or a preset that moves
    them must regenerate them (as rv40e_class's pin clearance did on 12-25)."""
    import runpy

    from rv_analysis.bagreader import run_context

    root = Path(__file__).resolve().parent.parent
    runpy.run_path(str(root / "bags" / "make_samples.py"), run_name="make_samples")["main"](["--out", str(tmp_path)])
    for name in ("seed002_run", "rv40e_hysteresis"):
        committed, fresh = blocks_from_bag(root / "bags" / name), blocks_from_bag(tmp_path / name)
        assert set(committed) == set(fresh), name
        for stream in committed:
            a, b = committed[stream], fresh[stream]
            assert len(a) == len(b), (name, stream)
            assert [x.t0_s for x in a] == pytest.approx([x.t0_s for x in b], abs=1e-9)
            np.testing.assert_allclose(np.concatenate([x.data for x in a]), np.concatenate([x.data for x in b]),
                                       rtol=1e-9, atol=1e-12, err_msg=f"{name} {stream}: regenerate the sample bags")
        ctx_a, ctx_b = run_context(root / "bags" / name), run_context(tmp_path / name)
        for ctx in (ctx_a, ctx_b):  # where and when it ran aside
            ctx.pop("start_time_utc", None)
            ctx.pop("host", None)
        assert ctx_a == ctx_b, name


def test_writer_splits_by_size_and_readers_agree(tmp_path, rig_blocks):
    from rosbags.highlevel import AnyReader

    def write(name, split_size_bytes):
        _write_rv_rig_bag(tmp_path / name, rig_blocks, split_size_bytes=split_size_bytes, chunk_size=16 * 1024,
                          context={"preset": "x"})
        return sorted((tmp_path / name).glob("*.mcap"))

    whole = write("whole", 0)
    assert len(whole) == 1
    files = write("split", whole[0].stat().st_size // 4)  # a quarter of the compressed run per file
    assert len(files) >= 3 and files[0].name == "split_0.mcap"
    with AnyReader([tmp_path / "split"]) as r:
        assert sum(c.msgcount for c in r.connections) == len(rig_blocks)
    got = blocks_from_bag(tmp_path / "split")
    assert sum(len(v) for v in got.values()) == len(rig_blocks)


KILL_SCRIPT = r"""
import sys, time
from rv_msgs_py.contract import BLOCK_STREAMS
from rv_rig.bag import Rosbag2Writer, block_to_cdr
from rv_sim_node.params import load_reducer
from rv_sim_node.rig import Rig
rig = Rig(load_reducer("seed002_rv")); rig.command(input_speed_rpm=1215, load_torque_nm=412)
w = Rosbag2Writer(sys.argv[1], chunk_size=64 * 1024)
for s in BLOCK_STREAMS:
    w.add_topic(f"/rv/blocks/{s}", "sensor_msgs/msg/PointCloud2")
n = 0
while True:
    for b in rig.advance(0.01):
        w.write(f"/rv/blocks/{b.stream}", int(b.t0_s * 1e9) + 1, block_to_cdr(w.store, b))
        n += 1
    print(n, flush=True)
"""


def test_bag_killed_with_sigkill_recovers_95_percent(tmp_path):
    import signal
    import subprocess
    import sys
    import time

    from rv_rig.bag import recover

    p = subprocess.Popen([sys.executable, "-c", KILL_SCRIPT, str(tmp_path / "killed")], stdout=subprocess.PIPE,
                         text=True)
    written = 0
    t_end = time.monotonic() + 60
    while time.monotonic() < t_end:
        line = p.stdout.readline()
        if line.strip().isdigit():
            written = int(line)
        if written >= 1500:
            break
    p.send_signal(signal.SIGKILL)
    p.wait()
    assert written >= 1500
    with pytest.raises(BagError, match="if its recorder was killed, `rv-rig bag recover "):  # not a bag before recovery
        blocks_from_bag(tmp_path / "killed")
    rep = recover(tmp_path / "killed")
    assert rep.truncated_files == 1
    got = blocks_from_bag(tmp_path / "killed")
    n = sum(len(v) for v in got.values())
    print(f"\nwritten before SIGKILL >= {written}, recovered {n} ({n / written:.1%})")
    assert n >= 0.95 * written
    mcap_bytes = {f.name: f.read_bytes() for f in (tmp_path / "killed").glob("*.mcap")}
    again = recover(tmp_path / "killed")  # a bag already whole: its files are left as they are
    assert (again.truncated_files, again.rewritten_files, again.messages) == (0, 0, rep.messages)
    assert {f.name: f.read_bytes() for f in (tmp_path / "killed").glob("*.mcap")} == mcap_bytes


def test_recover_leaves_a_whole_file_as_it_is_and_rewrites_one_without_its_footer(tmp_path):
    """`bag recover` on a whole bag rebuilds metadata.yaml but leaves its MCAP file byte for byte (it rewrote and
    rechunked it); a file cut at a record boundary, its summary and footer lost, is rewritten: it reads whole after."""
    import shutil

    from rv_rig.bag import recover

    bag = tmp_path / "seed002_run"
    shutil.copytree("bags/seed002_run", bag)
    mcap = next(bag.glob("*.mcap"))
    data = mcap.read_bytes()
    (bag / "metadata.yaml").unlink()
    rep = recover(bag)
    assert (rep.truncated_files, rep.rewritten_files, rep.messages) == (0, 0, 249)
    assert mcap.read_bytes() == data and (bag / "metadata.yaml").exists()
    assert sum(len(v) for v in blocks_from_bag(bag).values()) == 249
    summary_start = _summary_offset(data)
    assert 0 < summary_start < len(data)
    mcap.write_bytes(data[:summary_start])  # the data section whole, the summary, footer and end magic gone
    rep = recover(bag)
    assert rep.rewritten_files == 1 and rep.messages == 249
    assert sum(len(v) for v in blocks_from_bag(bag).values()) == 249


def _summary_offset(data: bytes) -> int:
    """Where an MCAP file's summary section starts (its footer's summary_start; the footer is the 29 bytes before
    the 8-byte end magic: opcode, length, summary_start, summary_offset_start, summary_crc)."""
    import struct

    footer = data[-8 - 29:-8]
    assert footer[0] == 0x02  # the footer's opcode
    return struct.unpack_from("<Q", footer, 9)[0]


@pytest.mark.parametrize("kind", ["truncated", "corrupt", "empty", "foreign", "missing", "other_suffix",
                                  "no_metadata"])
def test_cli_analyze_bad_sources_exit_nonzero_without_traceback(tmp_path, kind, capsys):
    """`analyze` and `bag info` on what is not a readable bag: exit code 2 and one line saying why (a bag directory
    without metadata.yaml, as a killed recorder leaves, names `rv-rig bag recover`)."""
    import shutil
    import subprocess
    import sys

    from rv_rig.cli import main

    if kind == "truncated":
        data = next(iter(Path("bags/seed002_run").glob("*.mcap"))).read_bytes()
        src = tmp_path / "t.mcap"
        src.write_bytes(data[: len(data) // 3])
    elif kind == "corrupt":
        src = tmp_path / "c.mcap"
        src.write_bytes(b"\x89MCAP0\r\n" + b"\xff" * 5000)
    elif kind == "empty":
        src = tmp_path / "emptybag"
        src.mkdir()
    elif kind == "foreign":
        src = tmp_path / "f.npz"
        np.savez(src, x=np.zeros(3))
    elif kind == "other_suffix":  # e.g. an HDF5 export: not read as an npz (numpy's pickle error)
        src = tmp_path / "run.h5"
        src.write_bytes(b"\x89HDF\r\n\x1a\n" + b"\0" * 100)
    elif kind == "no_metadata":
        src = tmp_path / "killed"
        src.mkdir()
        for f in Path("bags/seed002_run").glob("*.mcap"):
            shutil.copy(f, src / f.name)
    else:
        src = tmp_path / "nothing.mcap"
    p = subprocess.run([sys.executable, "-m", "rv_rig.cli", "analyze", str(src), "--preset", "seed002_rv"],
                       capture_output=True, text=True, timeout=60)
    assert p.returncode == 2, p.stderr
    assert "Traceback" not in p.stderr and p.stderr.startswith("rv-rig analyze:")
    said = {"foreign": "simulate --program", "other_suffix": "rosbag2 bag", "missing": "no such file or directory",
            "empty": "not a rosbag2 bag", "no_metadata": f"no metadata.yaml (a recorder killed before it closed the "
                                                       f"bag leaves none): `rv-rig bag recover {src}` rebuilds it"}
    assert said.get(kind, "") in p.stderr
    if kind in ("foreign", "other_suffix"):  # files of no bag at all: `bag info` says what a bag is (it raised
        # rosbags' AnyReaderError, "Unrecognized storage format", as a traceback)
        said[kind] = (f"rv-rig bag info: {src}: not a rosbag2 bag (a bag is a directory holding metadata.yaml, or "
                      f"one of its .mcap or .db3 files)\n")
    assert main(["bag", "info", str(src)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("rv-rig bag info: ") and err.count("\n") == 1 and said.get(kind, "") in err, err
    if kind == "missing":
        assert main(["bag", "recover", str(src)]) == 2
        err = capsys.readouterr().err
        assert err == f"rv-rig bag recover: {src}: no such directory (a bag is a directory of .mcap files)\n", err
        (tmp_path / "a_file").write_text("no bag")
        assert main(["bag", "recover", str(tmp_path / "a_file")]) == 2
        assert capsys.readouterr().err == (f"rv-rig bag recover: {tmp_path / 'a_file'}: not a directory (a bag is a "
                                           f"directory of .mcap files)\n")


@pytest.mark.parametrize("argv, message", [
    (["analyze", "bags/seed002_run", "--t-start", "5"],
     "rv-rig analyze: --t-start 5 s is past the end of bags/seed002_run: its samples span 0.800 s"),
    (["analyze", "bags/seed002_run", "--t-start", "0.5", "--t-end", "0.2"],
     "rv-rig analyze: --t-end 0.2 s must be after --t-start 0.5 s"),
    (["analyze", "bags/seed002_run", "--plots", "{tmp}/a_file/plots"],
     "rv-rig analyze: --plots: {tmp}/a_file is a file, not a directory"),
    (["compare", "bags/seed002_run", "bags/seed002_run", "--window-a", "0.5", "0.1", "--out", "{tmp}/c"],
     "rv-rig compare: --window-a END 0.1 s must be after --window-a START 0.5 s"),
    (["compare", "bags/seed002_run", "bags/seed002_run", "--window-b", "3", "4", "--out", "{tmp}/c"],
     "rv-rig compare: --window-b START 3 s is past the end of bags/seed002_run: its samples span 0.800 s"),
    (["compare", "bags/seed002_run", "bags/seed002_run", "--out", "{tmp}/a_file/c"],
     "rv-rig compare: --out: {tmp}/a_file is a file, not a directory"),
])
def test_analysis_windows_and_output_directories_that_cannot_be_are_one_line_before_any_work(tmp_path, capsys, argv,
                                                                                             message):
    """A window that starts after the source's last sample or ends before it starts, and a plots or report
    directory that cannot be made: exit code 2 and one line naming the option (they raised a traceback from the
    alignment, or from the plots after the whole analysis)."""
    from rv_rig.cli import main

    (tmp_path / "a_file").write_text("in the way of a directory")
    assert main([a.format(tmp=tmp_path) for a in argv]) == 2
    captured = capsys.readouterr()
    assert captured.err == message.format(tmp=tmp_path) + "\n" and captured.out == ""
    assert not (tmp_path / "c").exists()


@pytest.mark.parametrize("argv, message", [
    (["analyze", "bags/seed002_run", "--t-start", "nan"], "argument --t-start: must be a finite time >= 0 s (from "
                                                          "the first sample), got nan"),
    (["analyze", "bags/seed002_run", "--t-end", "-1"], "argument --t-end: must be a finite time >= 0 s"),
    (["analyze", "bags/seed002_run", "--ratio", "-3"], "argument --ratio: must be a positive finite number, got -3.0"),
    (["analyze", "bags/seed002_run", "--rated-torque-nm", "inf"], "argument --rated-torque-nm: must be a positive "
                                                                  "finite number, got inf"),
    (["compare", "a", "b", "--window-a", "0", "nan", "--out", "c"], "argument --window-a: must be a finite time"),
    (["compare", "a", "b", "--ratio", "0", "--out", "c"], "argument --ratio: must be a positive finite number"),
])
def test_analysis_options_out_of_range_are_refused_by_the_parser(capsys, argv, message):
    from rv_rig.cli import main

    with pytest.raises(SystemExit) as exc:
        main(argv)
    assert exc.value.code == 2 and message in capsys.readouterr().err


def test_analyze_takes_the_reducer_from_the_bag_s_recorded_context(tmp_path, rig_blocks, capsys):
    """rv-rig's recorder keeps the run's context (preset, program, ...) in the MCAP metadata: `analyze` needs no
    --preset for such a bag; a preset this install lacks is named, and --ratio/--rated-torque-nm stand in for it."""
    import json

    from rv_analysis.bagreader import run_context
    from rv_rig.cli import main

    assert run_context("bags/seed002_run")["preset"] == "seed002_rv"
    assert main(["analyze", "bags/seed002_run", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert 150.0 < d["stiffness"]["mean_nm_per_arcmin"] < 300.0

    _write_rv_rig_bag(tmp_path / "elsewhere", rig_blocks, context={"preset": "rv999_elsewhere"})
    assert run_context(tmp_path / "elsewhere")["preset"] == "rv999_elsewhere"
    assert main(["analyze", str(tmp_path / "elsewhere")]) == 2
    err = capsys.readouterr().err
    assert "recorded with preset 'rv999_elsewhere'" in err and "Traceback" not in err
    assert main(["analyze", str(tmp_path / "elsewhere"), "--ratio", "81", "--rated-torque-nm", "412", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["streams"]["encoders"]["samples"] > 0
    assert run_context(tmp_path / "no_such_bag") == {}


def test_a_bag_whose_reducer_file_has_gone_is_analysed_with_the_reducer_it_recorded(tmp_path, rig_blocks, capsys):
    """`rv-rig run` records the reducer's fields as the run had them (a file's, --set changes included): `analyze`
    takes those, so that a run on a reducer file that has since moved is still analysed (it was refused as "not
    available here"), with the recorded figures, not a preset's of the same name as it stands today. A recorded
    reducer this version cannot read leaves the preset's name to go by, as before."""
    import dataclasses
    import json

    from rv_rig.cli import _load_source, main

    red = load_reducer("seed002_rv")
    changed = dataclasses.replace(red, rated=dataclasses.replace(red.rated, torque_nm=500.0))
    _write_rv_rig_bag(tmp_path / "moved", rig_blocks, context={"preset": str(tmp_path / "gone" / "my_rv.yaml"),
                                                                "reducer": dataclasses.asdict(changed)})
    _, info, _ = _load_source(str(tmp_path / "moved"), None, None, None, None)
    assert info.rated_torque_nm == 500.0 and info.ratio == pytest.approx(81.0) and info.teeth == (16, 32, 40, 39)
    assert main(["analyze", str(tmp_path / "moved"), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["stiffness"]["mean_nm_per_arcmin"] > 150.0
    _, info, _ = _load_source(str(tmp_path / "moved"), None, "seed002_rv", None, None)  # the user's --preset rules
    assert info.rated_torque_nm == 412.0
    _write_rv_rig_bag(tmp_path / "old", rig_blocks, context={"preset": "rv999_elsewhere",
                                                              "reducer": {"name": "from another version"}})
    assert main(["analyze", str(tmp_path / "old")]) == 2
    assert "recorded with preset 'rv999_elsewhere'" in capsys.readouterr().err


def _strict_json(text: str):
    """json.loads that refuses NaN and Infinity, as RFC 8259, jq and JSON.parse do."""
    import json

    def refuse(name):
        raise ValueError(f"non-standard JSON constant {name}")

    return json.loads(text, parse_constant=refuse)


def test_json_reports_are_strict_json_with_null_for_figures_not_there(tmp_path, capsys):
    """rv40e_hysteresis has no accelerometer and no steady running: its TE and efficiency are invalid. In --json they
    are null (Python's json.dumps would write NaN, which no strict parser reads), in the text report "-"."""
    from rv_rig.cli import main

    assert main(["analyze", "bags/rv40e_hysteresis", "--json"]) == 0
    d = _strict_json(capsys.readouterr().out)
    assert d["te"]["valid"] is False and d["te"]["peak_to_peak_arcsec"] is None
    assert d["efficiency"]["efficiency"] is None
    assert d["hysteresis"]["valid"] and 100.0 < d["hysteresis"]["rigidity_nm_per_arcmin"] < 130.0
    # its clamped cycle is also a lost-motion test's single position, with the hysteresis figure's lost motion
    (pos,) = d["lost_motion"]["positions"]
    assert pos["lost_motion_arcmin"] == d["lost_motion"]["lost_motion_max_arcmin"] == pytest.approx(
        d["hysteresis"]["lost_motion_arcmin"], rel=1e-12)
    assert main(["analyze", "bags/rv40e_hysteresis", "--plots", str(tmp_path / "plots")]) == 0
    text = capsys.readouterr().out
    # the loop of the hysteresis figures and of the lost-motion position, the case thermometer's readings; no spectra
    # (no steady running, no accel)
    assert sorted(p.name for p in (tmp_path / "plots").iterdir()) == ["case_temperature.png", "hysteresis.png",
                                                                      "lost_motion.png"]
    assert all(p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" for p in (tmp_path / "plots").iterdir())
    assert "nan" not in text.lower().replace("nan_samples", "")
    assert main(["compare", "bags/rv40e_hysteresis", "bags/rv40e_hysteresis", "--out", str(tmp_path / "cmp"),
                 "--json"]) == 0
    rows = {r["metric"]: r for r in _strict_json(capsys.readouterr().out)["metrics"]}
    assert rows["TE peak-to-peak"]["A"] is None and rows["torsional rigidity"]["difference"] == 0.0
    assert rows["lost motion, max"]["A"] == pos["lost_motion_arcmin"] and rows["lost motion, max"]["valid"]
    report = (tmp_path / "cmp" / "report.md").read_text()
    assert "| TE peak-to-peak | arcsec | - | - | - | - | no |" in report and "nan" not in report
    assert main(["compare", "bags/rv40e_hysteresis", "bags/rv40e_hysteresis", "--out", str(tmp_path / "cmp")]) == 0
    assert "nan" not in capsys.readouterr().out


def test_the_run_summary_takes_the_sim_s_last_recorded_status_from_the_bag(tmp_path):
    """`rv-rig run` reports the sim's schedule from the last rv_sim_node status the bag recorded on /diagnostics
    (a live subscriber that matched late can miss a short program's only one); other nodes' statuses are not it."""
    from rosbags.rosbag2 import Reader, StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    from rv_rig.run import _last_sim_status, _sim_schedule

    store = get_typestore(Stores.ROS2_JAZZY)
    D = store.types
    arr_t, st_t, kv_t = (D["diagnostic_msgs/msg/DiagnosticArray"], D["diagnostic_msgs/msg/DiagnosticStatus"],
                         D["diagnostic_msgs/msg/KeyValue"])
    hdr = D["std_msgs/msg/Header"](stamp=D["builtin_interfaces/msg/Time"](sec=0, nanosec=0), frame_id="")

    def status(name, **values):
        return st_t(level=0, name=name, message="", hardware_id="",
                    values=[kv_t(key=k, value=v) for k, v in values.items()])

    sched = {"max_lag_s": "0.004000", "period_work_p50_s": "0.000350", "period_work_p99_s": "0.001500",
             "period_work_max_s": "0.004000"}
    with Writer(tmp_path / "bag", version=9, storage_plugin=StoragePlugin.MCAP) as w:
        conn = w.add_connection("/diagnostics", arr_t.__msgtype__, typestore=store)
        for k, msg in enumerate([[status("rv_sim_node", overruns="5", **sched)],
                                 [status("rv_sim_node", overruns="7", **sched)],
                                 [status("rv_analysis_node", overruns="99")]]):
            w.write(conn, k, store.serialize_cdr(arr_t(header=hdr, status=msg), arr_t.__msgtype__))
    with Reader(tmp_path / "bag") as r:
        values = _last_sim_status(r)
    assert values["overruns"] == "7"
    got = _sim_schedule(values)
    assert got == {"overruns": 7, "max_lag_s": 0.004, "period_work_p50_s": 0.00035, "period_work_p99_s": 0.0015,
                   "period_work_max_s": 0.004}
    assert _sim_schedule({"overruns": "1"}) is None  # a status without the schedule's figures


def test_analyze_of_a_bag_holding_two_runs_reports_the_last_and_says_so(tmp_path, rig_blocks, capsys):
    """A recording across the sim's reset holds two runs whose sequence numbers both start at 0."""
    import dataclasses

    from rv_rig.cli import main

    second = [dataclasses.replace(b, t0_s=b.t0_s + 5.0) for b in rig_blocks]
    _write_bag(tmp_path / "two_runs", rig_blocks + second)
    assert main(["analyze", str(tmp_path / "two_runs"), "--preset", "seed002_rv"]) == 0
    out = capsys.readouterr().out
    assert "stream encoders: 2001 samples, ok; the last of 2 runs" in out and "2001 earlier samples left out" in out
    assert "window 5 - 5.2 s" in out
