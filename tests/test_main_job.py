"""The main job, README command 1: `rv-rig run` as a user starts it (its own process, which starts the sim node, the
analysis node and the recorder in theirs), over real DDS on localhost and a test-chosen domain."""

import json
import math
import re
import subprocess
import sys

import numpy as np
import pytest
import yaml

pytest.importorskip("rclpy")


def test_rv_rig_run_prints_live_figures_and_writes_a_bag_that_reads_back(ros_env, tmp_path, seed002):
    from rv_msgs_py.units import RAD_PER_ARCMIN
    from rv_sim_node.statics import static_twist_rad

    proc = subprocess.run([sys.executable, "-m", "rv_rig.cli", "run", "--bags", str(tmp_path), "--json"], env=ros_env,
                          capture_output=True, text=True, timeout=240)
    assert proc.returncode == 0, proc.stderr[-3000:]
    summary = json.loads(proc.stdout)
    assert summary["failures"] == [] and summary["exit_codes"] == {"analysis": 0, "recorder": 0}

    # the live table on stderr: a row per analysis window, the program's step named, no "nan" for a figure not
    # there yet (TE before its window is long enough shows "-")
    # the recorder and the analysis node run at a lower CPU priority than the sim (its realtime periods come first)
    assert "recorder and analysis node at nice" in proc.stderr
    # the sim's own account of its schedule, from its last /diagnostics
    sched = summary["sim_schedule"]
    assert isinstance(sched["overruns"], int) and sched["overruns"] >= 0 and sched["max_lag_s"] >= 0
    assert 0 < sched["period_work_p50_s"] <= sched["period_work_p99_s"] <= sched["period_work_max_s"] < 1.0
    rows = [line for line in proc.stderr.splitlines() if re.match(r"^\s*\d+\.\d{3}\s+[a-z_]+\(", line)]
    assert rows and rows[-1].split()[1].startswith("hold("), proc.stderr[-3000:]
    assert not any("nan" in r for r in rows), rows
    last = rows[-1].split()
    assert float(last[0]) == pytest.approx(0.8, abs=0.011)  # seed002_run: 0.2 s of ramps, then a 0.6 s hold

    # the bag: every block of the 0.8 s program (10 ms blocks), as the recorder's rosbag2 metadata counts them too
    counts = summary["bag_message_counts"]
    for stream in ("encoders", "torque", "accel"):
        assert counts[f"/rv/blocks/{stream}"] == 80, counts
    assert counts["/rv/joint_states"] > 0 and counts["/rv/figures"] > 0
    # the case thermometer at 10 Hz (0, 0.1, ..., 0.8 s): a block of one sample each (reliable: all of them), and its
    # display message (best effort, as every display topic: one can be lost, as in a cold suite on 12-25, 8 of 9)
    assert counts["/rv/blocks/temperature"] == 9 and 1 <= counts["/rv/temperature/case"] <= 9, counts
    bag_dir = next(tmp_path.glob("seed002_rv_seed002_run_*"))
    from rosbags.highlevel import AnyReader

    with AnyReader([bag_dir]) as reader:  # an independent reader: sensor_msgs/Temperature in degrees Celsius
        conns = [c for c in reader.connections if c.topic == "/rv/temperature/case"]
        assert conns and conns[0].msgtype == "sensor_msgs/msg/Temperature"
        temps_c = [reader.deserialize(raw, c.msgtype).temperature for c, _, raw in reader.messages(connections=conns)]
    assert len(temps_c) == counts["/rv/temperature/case"]
    assert all(abs(t - 20.0) < 0.06 for t in temps_c), temps_c  # frictionless: the room
    meta = yaml.safe_load((bag_dir / "metadata.yaml").read_text())
    info = meta["rosbag2_bagfile_information"]
    assert {t["topic_metadata"]["name"]: t["message_count"] for t in info["topics_with_message_count"]} == counts

    # what the analysis received: every sample (0.8 s at 10 kHz and 25.6 kHz, both ends), none lost
    received = summary["analysis_counts"]
    assert received["encoders"]["samples"] == 8001 and received["accel"]["samples"] == 20481
    assert received["temperature"]["samples"] == 9
    assert all(c["missing"] == 0 and c["gaps"] == 0 for c in received.values()), received

    # the last window's figures: at rated load the secant stiffness T / twist is the statics' within 3 % (the
    # running mean carries the time-varying mesh stiffness); TE and vibration are there and finite
    fig = summary["final_figures"]
    rated = seed002.rated.torque_nm
    static_k = rated / (static_twist_rad(seed002, np.array([rated]))[0] / RAD_PER_ARCMIN)
    assert fig["stiffness"]["mean_nm_per_arcmin"] == pytest.approx(static_k, rel=0.03)
    assert float(last[2]) == pytest.approx(fig["stiffness"]["mean_nm_per_arcmin"], abs=0.01)
    assert math.isfinite(fig["te"]["peak_to_peak_arcsec"]) and fig["te"]["peak_to_peak_arcsec"] > 0
    assert 0 < fig["vibration"]["rms_g"] < 1 and fig["vibration"]["iso_zone"] in "ABCD"

    # the whole run, from the bag at the run's end: the batch figures of the same bag (rv-rig analyze's)
    from rv_analysis.bagreader import blocks_from_bag
    from rv_analysis.figures import ReducerInfo, analyze

    batch = analyze(blocks_from_bag(bag_dir), ReducerInfo(81.0, rated, (16, 32, 40, 39))).to_dict()
    whole = summary["whole_run_figures"]
    assert summary["whole_run_note"] == "" and whole["te"]["peak_to_peak_arcsec"] == batch["te"]["peak_to_peak_arcsec"]
    assert whole["stiffness"]["mean_nm_per_arcmin"] == batch["stiffness"]["mean_nm_per_arcmin"]


def test_rv_rig_run_on_a_rig_config_samples_at_its_rates_and_records_them(ros_env, tmp_path):
    """`rv-rig run --rig-config`: the sim node samples at the file's rates (its rate parameters left to the file;
    they used to override it with their defaults), and the bag's context records the sensors the run had. With
    `--set` the sim node runs the changed reducer (friction in its crank bearings: an efficiency below the
    frictionless preset's 0.9999), and the context records the settings and that reducer."""
    from rv_analysis.bagreader import run_context

    rig = {"sensors": {"input_encoder": {"rate_hz": 5000.0}, "output_encoder": {"rate_hz": 5000.0},
                       "accelerometer": {"rate_hz": 51200.0}}, "seed": 4}
    (tmp_path / "rig.yaml").write_text(yaml.safe_dump(rig))
    proc = subprocess.run([sys.executable, "-m", "rv_rig.cli", "run", "--bags", str(tmp_path), "--pacing", "fast",
                           "--rig-config", str(tmp_path / "rig.yaml"),
                           "--set", "friction.crank_bearings.coefficient=0.003",
                           "--set", "friction.crank_bearings.bore_diameter_mm=26", "--json"], env=ros_env,
                          capture_output=True, text=True, timeout=240)
    assert proc.returncode == 0, proc.stderr[-3000:]
    summary = json.loads(proc.stdout)
    received = summary["analysis_counts"]
    assert received["encoders"]["samples"] == 4001 and received["torque"]["samples"] == 8001
    assert received["accel"]["samples"] == 40961
    context = run_context(next(tmp_path.glob("seed002_rv_seed002_run_*")))
    assert context["seed"] == 4 and context["rig_config"] == str(tmp_path / "rig.yaml")
    assert context["sensors"]["output_encoder"]["rate_hz"] == 5000.0
    assert context["sensors"]["accelerometer"]["rate_hz"] == 51200.0
    assert context["settings"] == ["friction.crank_bearings.coefficient=0.003",
                                   "friction.crank_bearings.bore_diameter_mm=26"]
    assert context["reducer"]["friction"]["crank_bearings"]["bore_diameter_m"] == pytest.approx(0.026)
    assert "with friction.crank_bearings.coefficient=0.003" in proc.stderr
    eff = summary["final_figures"]["efficiency"]
    assert eff["valid"] and 0.9 < eff["efficiency"] < 0.999, eff


@pytest.mark.parametrize("how", ["ctrl_c", "sigterm"])
def test_an_interrupted_main_job_stops_its_nodes_closes_the_bag_and_says_so(ros_env, tmp_path, how):
    """Ctrl-C (SIGINT to the whole process group, as a terminal sends it) or a SIGTERM to `rv-rig run` alone, in
    the middle of a 20 s program: the nodes stop, the bag is closed and reads back, the summary says the run was
    interrupted, and the exit code is 128 + the signal. rclpy's handler raised ExternalShutdownException out of the
    live table before (no summary), and a SIGTERM left the three nodes running."""
    import os
    import signal
    import time

    from rosbags.highlevel import AnyReader

    program = tmp_path / "long_hold.yaml"
    program.write_text(yaml.safe_dump({"name": "long_hold", "steps": [
        {"ramp_speed": {"to_rpm": 300, "over_s": 0.2}}, {"hold": {"duration_s": 20.0}}]}))
    proc = subprocess.Popen([sys.executable, "-m", "rv_rig.cli", "run", "--program", str(program), "--bags",
                             str(tmp_path / "bags"), "--json"], env=ros_env, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, start_new_session=True)
    lines: list[str] = []
    try:
        for line in proc.stderr:  # until the live table has a row: the program runs
            lines.append(line)
            if re.match(r"^\s*\d+\.\d{3}\s+hold\(", line):
                break
        if how == "ctrl_c":
            os.killpg(proc.pid, signal.SIGINT)
        else:
            proc.send_signal(signal.SIGTERM)
        sent = time.monotonic()
        out, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    took_s = time.monotonic() - sent
    err = "".join(lines) + err
    sig = signal.SIGINT if how == "ctrl_c" else signal.SIGTERM
    assert proc.returncode == 128 + sig, err[-3000:]
    assert "Traceback" not in err, err[-3000:]
    assert f"rv-rig run: interrupted ({sig.name}): stopping the nodes; the bag keeps what was recorded" in err
    summary = json.loads(out)
    assert summary["interrupted"] == sig.name
    assert summary["failures"][0] == f"interrupted ({sig.name}) before the program's end"
    assert summary["exit_codes"]["recorder"] == 0, summary
    assert took_s < 15.0  # they stopped, not waited out
    time.sleep(0.5)
    nodes = subprocess.run(["pgrep", "-s", str(proc.pid)], capture_output=True, text=True).stdout.split()
    assert nodes == [], f"processes left in the run's session: {nodes}"
    bag_dir = next((tmp_path / "bags").glob("*_long_hold_*"))
    with AnyReader([bag_dir]) as reader:  # closed: metadata.yaml written, the MCAP's summary readable
        n_blocks = sum(1 for c, _, _ in reader.messages() if c.topic == "/rv/blocks/encoders")
    assert 0 < n_blocks == summary["bag_message_counts"]["/rv/blocks/encoders"] < 2000
