"""The virtual rig: programs, sensors, controllers and the issue's must-show figures."""

import dataclasses
import math

import numpy as np
import pytest

from rv_analysis.figures import ReducerInfo, analyze
from rv_sim_node.params import ParameterError, load_reducer
from rv_sim_node.rig import Rig, list_programs, load_program
from rv_sim_node.rig.program import apply_variant, parse_program


@pytest.mark.parametrize("name", list_programs())
def test_shipped_programs_load(name):
    p = load_program(name)
    assert p.steps and p.description and p.source


@pytest.mark.parametrize("steps, fragment", [
    ([{"ramp_speed": {"to_rpm": 100}}], "steps[0] (ramp_speed).over_s"),
    ([{"spin": {}}], "unknown step kind"),
    ([{"hold": {"duration_s": -1}}], "must not be negative"),
    ([{"ramp_load": {"over_s": 1}}], "exactly one of to_nm or to_percent_rated"),
    ([{"hold": {"duration_s": "long"}}], "must be a finite number"),
    ([{"torque_cycle": {"amplitude_percent_rated": 100, "cycles": 1.5, "rate_percent_per_s": 2}}], "integer"),
    ([{"hold": {"duration_s": 1}, "lock_input": {}}], "one key"),
    ([], "non-empty list"),
])
def test_bad_program_names_the_step(steps, fragment):
    with pytest.raises(ParameterError) as exc:
        parse_program({"name": "x", "steps": steps}, "x.yaml")
    assert fragment in str(exc.value)


@pytest.mark.parametrize("t_s, kind", [(0.0, "ramp_speed"), (0.05, "ramp_speed"), (0.1, "ramp_load"),
                                       (0.15, "ramp_load"), (0.31, "hold"), (0.8, "hold"), (0.81, None)])
def test_step_at_follows_the_program_s_durations(t_s, kind):
    from rv_sim_node.params import load_reducer
    from rv_sim_node.rig.program import segments, step_at

    segs = segments(load_program("seed002_run"), load_reducer("seed002_rv").rated.torque_nm, 81.0)
    step = step_at(segs, t_s)
    assert (step.kind if step else None) == kind
    # a time from ROS-time stamps (rounded to 0.24 us at 1.8e9 s) a hair past the end is the last step's with a
    # tolerance, and past the end without one
    if t_s == 0.8:
        assert step_at(segs, t_s + 2.4e-7) is None and step_at(segs, t_s + 2.4e-7, tol_s=1e-6).kind == "hold"
        assert step_at(segs, 0.1 - 2.4e-7, tol_s=1e-6).kind == "ramp_load"


def test_unknown_program():
    with pytest.raises(ParameterError, match="unknown program"):
        load_program("warp_drive")


@pytest.fixture(scope="module")
def seed002_run():
    return Rig(load_reducer("seed002_rv"), load_program("seed002_run"), seed=3).collect()


def test_streams_rates_sequence_numbers_and_times(seed002_run):
    enc, tq, acc = (seed002_run.streams[k] for k in ("encoders", "torque", "accel"))
    assert enc.rate_hz == 10000 and tq.rate_hz == 10000 and acc.rate_hz == 25600
    assert enc.n == 8001 and acc.n == 20481  # 0 .. 0.8 s inclusive
    assert enc.seq0 == 0 and acc.seq0 == 0


def test_blocks_carry_contiguous_sequence_numbers():
    rig = Rig(load_reducer("seed002_rv"), load_program("seed002_run"))
    last = {}
    for blocks in rig.blocks(block_s=0.0037, duration_s=0.05):
        for b in blocks:
            if b.stream in last:
                assert b.seq0 == last[b.stream] + 1
                assert b.t0_s == pytest.approx(b.seq0 * b.period_s, abs=1e-12)
            last[b.stream] = b.seq0 + b.n - 1


@pytest.mark.parametrize("kwargs, field", [
    ({"block_s": 0.0}, "block_s"), ({"block_s": math.nan}, "block_s"),
    ({"duration_s": -0.1}, "duration_s"), ({"duration_s": math.inf}, "duration_s"),
])
def test_rig_run_refuses_bad_block_or_duration(kwargs, field):
    rig = Rig(load_reducer("seed002_rv"), load_program("seed002_run"))
    with pytest.raises(ParameterError, match=rf"(?s)rig run.*{field}"):
        next(rig.blocks(**kwargs))
    assert rig.t == 0.0  # nothing was simulated


def test_warm_up_leaves_the_rig_as_it_was():
    red, prog = load_reducer("seed002_rv"), load_program("seed002_run")
    warmed, fresh = Rig(red, prog, seed=5), Rig(red, prog, seed=5)
    assert warmed.warm_up(2e-3) >= 0.0
    assert warmed.t == 0.0
    for a, b in zip(warmed.advance(5e-3), fresh.advance(5e-3)):
        assert a.stream == b.stream and a.seq0 == b.seq0 == 0
        assert np.array_equal(a.data, b.data)


def test_control_periods_give_the_streams_of_blocks():
    """The sim node's 1 ms control periods and 10 ms blocks take the same steps, sample instants and noise: the
    streams agree sample for sample, but for the Newton iterations' own differences (a chunk's first step predicts
    from a_n alone), far inside the sensors' noise and resolution (rv40e_class: friction, the heat balance)."""
    red, prog = load_reducer("rv40e_class"), load_program("seed002_run")
    rig = Rig(red, prog, seed=7)
    blocks = rig.collect(block_s=0.01, duration_s=0.2).streams
    periods = Rig(red, prog, seed=7).collect(block_s=0.001, duration_s=0.2).streams
    assert blocks.keys() == periods.keys() == {"encoders", "torque", "accel", "temperature"}
    for name, b in blocks.items():
        p = periods[name]
        assert (p.n, p.seq0, p.t0_s, p.period_s) == (b.n, b.seq0, b.t0_s, b.period_s), name
    assert np.max(np.abs(periods["encoders"].data - blocks["encoders"].data)) <= 1.01 * rig.enc_in.res  # a count
    assert np.max(np.abs(periods["torque"].data - blocks["torque"].data)) < 1e-4  # N.m; noise 4e-3 rms
    acc_b, acc_p = blocks["accel"].data, periods["accel"].data
    assert np.all(np.abs(acc_p - acc_b) <= 0.02 * np.std(acc_b, axis=0) + 1e-12)
    assert np.array_equal(periods["temperature"].data, blocks["temperature"].data)


def test_same_seed_bit_identical_other_seed_differs(seed002_run):
    again = Rig(load_reducer("seed002_rv"), load_program("seed002_run"), seed=3).collect(duration_s=0.1)
    other = Rig(load_reducer("seed002_rv"), load_program("seed002_run"), seed=4).collect(duration_s=0.1)
    n = again.streams["torque"].n
    for k in ("encoders", "torque", "accel"):
        m = again.streams[k].n
        assert np.array_equal(again.streams[k].data, seed002_run.streams[k].data[:m])
    assert not np.array_equal(other.streams["torque"].data, seed002_run.streams["torque"].data[:n])


def test_encoder_quantization(seed002_run):
    enc = seed002_run.streams["encoders"]
    res_in, res_out = 2 * math.pi / 2 ** 20, 2 * math.pi / 2 ** 23
    assert np.allclose(enc.data[:, 0] / res_in, np.round(enc.data[:, 0] / res_in), atol=1e-6)
    assert np.allclose(enc.data[:, 1] / res_out, np.round(enc.data[:, 1] / res_out), atol=1e-6)


def test_seed002_run_speed_torque_and_te_harmonics(seed002_run):
    info = ReducerInfo(81.0, 412.0, (16, 32, 40, 39))
    rep = analyze(seed002_run.streams, info, t_range=(0.2, 0.8))
    assert rep.input_speed_rpm == pytest.approx(1215.0, rel=2e-3)
    assert rep.efficiency.efficiency == pytest.approx(1.0, abs=2e-3)  # lossless model
    labels = {p.label for p in rep.te.peaks}
    assert {"first_stage_mesh_hz", "2x first_stage_mesh_hz"} <= labels


def test_machining_error_gives_crank_rotation_harmonic():
    red = load_reducer("seed002_rv")
    red = dataclasses.replace(red, errors=dataclasses.replace(red.errors, e_theta_eg_rad=math.radians(0.002)))
    run = Rig(red, load_program("seed002_run")).collect()
    rep = analyze(run.streams, ReducerInfo(81.0, 412.0, (16, 32, 40, 39)), t_range=(0.2, 0.8))
    top = max(rep.te.peaks, key=lambda p: p.amplitude)
    assert top.label == "crank_rotation_hz" and top.frequency == pytest.approx(10.0, abs=0.5)


def test_rv40e_class_hysteresis_in_catalogue_class():
    rig = Rig(load_reducer("rv40e_class"), load_program("hysteresis"))
    run = rig.collect()
    rep = analyze(run.streams, ReducerInfo(81.0, 412.0))
    h = rep.hysteresis
    assert h is not None and h.valid, h.reason if h else "no hysteresis"
    assert 100.0 <= h.rigidity_nm_per_arcmin <= 130.0
    assert 0.3 <= h.lost_motion_arcmin <= 0.6
    # the discs cross their pin clearance twice per cycle: every step there must still converge (a stale stopping
    # estimate once let 16000 of the 160000 steps hit the iteration limit and moved the lost motion by 14 %)
    stats = rig.stepper.stats
    assert stats["unconverged_steps"] <= 16
    assert stats["iterations"] / rig.stepper.step_count < 1.2


def test_te_accuracy_turns_the_output_a_revolution_each_way_and_holds_between():
    """The te_accuracy program (10 % rated load, +360 deg of output at 5 rpm, a 0.2 s hold, -360 deg): each move
    lands on its target, the hold keeps the position the first move reached (a step after a move has no profile
    of its own: it crashed the rig before), and the analysis gives the TE over the loaded moves and no efficiency,
    the run ending at rest."""
    rig = Rig(load_reducer("seed002_rv"), load_program("te_accuracy"))
    run = rig.collect()
    assert rig.t == pytest.approx(rig.program_duration_s()) and rig.program_done
    enc = run.streams["encoders"]
    t, th_out = enc.times_s(), enc.channel("output_angle_rad")
    starts = {desc.split("(")[0] + ("+" if "=360" in desc else "-" if "=-360" in desc else ""): t0
              for t0, desc in run.step_log}

    def out_deg(at_s: float) -> float:
        return math.degrees(th_out[np.searchsorted(t, at_s - 1e-9)])

    first, hold, back = starts["rotate_output+"], starts["hold"], starts["rotate_output-"]
    assert out_deg(hold) - out_deg(first) == pytest.approx(360.0, abs=0.01)
    assert out_deg(t[-1]) - out_deg(back) == pytest.approx(-360.0, abs=0.01)
    held = (t >= hold) & (t < back)
    assert math.degrees(np.ptp(th_out[held])) * 3600.0 < 20.0  # arcsec: settling after the stop, no drift
    rep = analyze(run.streams, ReducerInfo(81.0, 412.0))
    assert rep.te.valid and 0.1 < rep.te.peak_to_peak_arcsec < 1.5
    assert rep.te.t_start_s >= back - 0.5
    assert not rep.efficiency.valid and "at the window's end" in rep.efficiency.reason


def test_lost_motion_program_gives_the_lost_motion_at_four_output_positions():
    """rv40e_class through the lost_motion program (input clamped, +-5 % rated cycles at four output positions 90
    deg apart): rv-rig analyze's lost-motion section has four positions, each with the static lost motion the
    statics solver gives (0.450 arcmin; the nominal reducer is the same at every position)."""
    from rv_sim_node.statics import static_figures

    red = load_reducer("rv40e_class")
    run = Rig(red, load_program("lost_motion")).collect()
    lm = analyze(run.streams, ReducerInfo(81.0, 412.0)).lost_motion
    assert lm is not None and lm.valid and len(lm.positions) == 4
    ref = static_figures(red).lost_motion_arcmin
    for p, deg in zip(lm.positions, (0.0, 90.0, 180.0, 270.0)):
        assert p.lost_motion_arcmin == pytest.approx(ref, rel=0.01)
        assert p.output_position_deg == pytest.approx(deg, abs=0.05)
    assert 0.3 <= lm.lost_motion_max_arcmin <= 0.6


def test_hysteresis_program_measures_the_static_rigidity_at_its_output_position():
    """seed000_prvt's internal mesh stiffness varies along its cycle, so its rigidity depends on the output
    position: the hysteresis program, run from the nominal configuration (output position 0), measures the statics'
    curve at that position, not the mean-stiffness catalogue figure, which lies 17 % below it."""
    from rv_sim_node.statics import static_figures

    red = load_reducer("seed000_prvt")
    h = analyze(Rig(red, load_program("hysteresis")).collect().streams, ReducerInfo(81.0, 300.0)).hysteresis
    at_zero, mean = static_figures(red, input_angle_rad=0.0), static_figures(red)
    assert h.valid and h.rigidity_nm_per_arcmin == pytest.approx(at_zero.torsional_rigidity_nm_per_arcmin, rel=0.005)
    assert h.lost_motion_arcmin == pytest.approx(at_zero.lost_motion_arcmin, rel=0.01)
    assert mean.torsional_rigidity_nm_per_arcmin < 0.9 * at_zero.torsional_rigidity_nm_per_arcmin
    # the RV presets' meshes barely vary: their mean figure is every position's
    rv = load_reducer("seed002_rv")
    assert static_figures(rv, input_angle_rad=math.radians(90.0 * 81)).torsional_rigidity_nm_per_arcmin == \
        pytest.approx(static_figures(rv).torsional_rigidity_nm_per_arcmin, rel=0.002)


def test_rv320e_vibration_rises_with_speed_and_falls_with_damping():
    red = load_reducer("rv320e")
    prog = load_program("seed001_speeds")
    rms = {}
    for var in prog.variants:
        run = Rig(apply_variant(red, var), prog).collect()
        vals = []
        for a, b in ((0.6, 1.0), (1.3, 1.7), (2.0, 2.4)):
            rep = analyze({"accel": run.streams["accel"]}, ReducerInfo(81.0, 3136.0), t_range=(a, b))
            vals.append(rep.vibration.rms_m_s2)
        rms[var["damping_ratio"]] = vals
    for vals in rms.values():
        assert vals[0] < vals[1] < vals[2]
    assert all(h < lo for h, lo in zip(rms[0.06], rms[0.03]))


def test_hil_commands_take_effect_at_the_next_step():
    rig = Rig(load_reducer("seed002_rv"))  # no program: command mode
    rig.command(input_speed_rpm=600.0)
    rig.advance(0.3)
    w = rig.stepper.v[rig.model.drive] * 60 / (2 * math.pi)
    assert w == pytest.approx(600.0, rel=0.01)
    rig.command(load_torque_nm=200.0)
    rig.advance(0.2)
    assert rig.stepper.v[rig.model.drive] * 60 / (2 * math.pi) == pytest.approx(600.0, rel=0.01)
    rig.command(lock_input=True)
    rig.advance(0.05)
    assert rig.stepper.v[rig.model.drive] == 0.0
    with pytest.raises(ValueError, match="finite"):
        rig.command(input_speed_rpm=float("nan"))


def test_compiled_sos_filter_equals_scipy():
    import scipy.signal

    from rv_sim_node.rig.sensors import sosfilt_state

    rng = np.random.default_rng(0)
    sos = scipy.signal.butter(4, 1000.0, fs=25600.0, output="sos")
    x = rng.normal(size=(3000, 3))
    zi = np.zeros((sos.shape[0], 3, 2))
    y = np.vstack([sosfilt_state(sos, x[:1000], zi), sosfilt_state(sos, x[1000:], zi)])  # state across blocks
    assert np.allclose(y, scipy.signal.sosfilt(sos, x, axis=0), rtol=0, atol=1e-12)


def test_compiled_sensor_readings_equal_their_numpy_formulas():
    """The encoders, torque flanges and accelerometer read in compiled loops (a few samples per control period);
    their numpy formulation, on the same filter state and noise draws, gives the same readings bit for bit, in
    blocks or at once, with the clipping at the ranges and a NaN staying NaN."""
    import scipy.signal

    from rv_sim_node.rig.config import AccelerometerConfig, EncoderConfig, TorqueSensorConfig
    from rv_sim_node.rig.sensors import Accelerometer, Encoder, TorqueSensor, sosfilt_state

    n = 2000
    t = np.arange(n) / 10000.0
    # encoder: harmonics then rounding to its resolution (numpy's sin and the compiled one may differ in an ulp:
    # a reading can then land on the next step, never further)
    enc_cfg = EncoderConfig(bits=16, error_harmonics=[[1.0, 2e-4, 0.3], [2.0, 5e-5, -1.0]])
    ang = 30.0 * t + 0.01 * np.sin(50.0 * t)
    e = ang + sum(amp * np.sin(order * ang + ph) for order, amp, ph in enc_cfg.error_harmonics)
    res = 2.0 * np.pi / 2 ** 16
    ref = np.floor(e / res + 0.5) * res
    got = np.concatenate([Encoder(enc_cfg).measure(ang[:777]), Encoder(enc_cfg).measure(ang[777:])])
    assert np.max(np.abs(got - ref)) <= res * (1 + 1e-9) and np.mean(got == ref) > 0.999
    strided = np.empty((n, 2))
    Encoder(enc_cfg).measure(np.column_stack([ang, ang])[:, 1], strided[:, 1])  # a block's column, in place
    assert np.array_equal(strided[:, 1], got)
    # torque flange: low-pass from the first sample's steady state, offset, noise, range
    tq_cfg = TorqueSensorConfig(range_nm=100.0, noise_rms_nm=0.5, bandwidth_hz=800.0, offset_nm=0.25)
    x = 120.0 * np.sin(2 * np.pi * 40.0 * t)
    sensor = TorqueSensor(tq_cfg, np.random.default_rng(7))
    got = np.concatenate([sensor.measure(x[:333]), sensor.measure(x[333:])])
    sos = scipy.signal.butter(2, 800.0, fs=10000.0, output="sos")
    zi = np.ascontiguousarray(scipy.signal.sosfilt_zi(sos)[:, None, :] * x[0])
    y = sosfilt_state(sos, x[:, None].copy(), zi)[:, 0] + 0.25 + np.random.default_rng(7).normal(0.0, 0.5, n)
    assert np.array_equal(got, np.minimum(np.maximum(y, -100.0), 100.0))
    assert np.max(got) == 100.0 and np.min(got) == -100.0
    assert np.isnan(sensor.measure(np.array([np.nan]))[0])
    # accelerometer: resonance and low-pass, the sensor's range, volts + noise, the DAQ's range and steps (halves
    # to even, as numpy rounds)
    acc_cfg = AccelerometerConfig(rate_hz=10000.0, range_g=5.0, bandwidth_hz=3000.0, mounted_resonance_hz=4000.0,
                                  daq_range_v=0.45, daq_bits=12, noise_density_g_per_sqrt_hz=1e-3)
    a = np.column_stack([60.0 * np.sin(2 * np.pi * 300.0 * t), 3.0 * np.cos(2 * np.pi * 900.0 * t), 0.0 * t])
    acc = Accelerometer(acc_cfg, np.random.default_rng(11))
    got = np.vstack([acc.measure(a[:1001]), acc.measure(a[1001:])])
    ref_acc = Accelerometer(acc_cfg, np.random.default_rng(11))
    zi = np.ascontiguousarray(scipy.signal.sosfilt_zi(ref_acc.filt.sos)[:, None, :] * a[0][None, :, None])
    y = sosfilt_state(ref_acc.filt.sos, a.copy(), zi)
    y = np.minimum(np.maximum(y, -ref_acc.range_m_s2), ref_acc.range_m_s2)
    volts = y * ref_acc.true_v_per_m_s2 + np.random.default_rng(11).normal(0.0, ref_acc.noise_v, y.shape)
    volts = np.minimum(np.maximum(volts, -0.45), 0.45)
    ref = np.round(volts / ref_acc.lsb_v) * ref_acc.lsb_v * ref_acc.nominal_m_s2_per_v
    assert np.array_equal(got, ref)
    assert np.max(np.abs(got[:, 0])) == pytest.approx(0.45 / 0.1 * 9.80665, rel=1e-3)  # the DAQ clipped x
    assert np.isnan(acc.measure(np.full((1, 3), np.nan))).all()


def _accel(**kw):
    from rv_sim_node.rig.config import AccelerometerConfig
    from rv_sim_node.rig.sensors import Accelerometer

    cfg = AccelerometerConfig(noise_density_g_per_sqrt_hz=0.0, bandwidth_hz=11000.0, mounted_resonance_hz=30000.0,
                              **kw)
    return Accelerometer(cfg, np.random.default_rng(0))


def _sine_g(amp_g, n=25600, hz=160.0):
    t = np.arange(n) / 25600.0
    x = amp_g * 9.80665 * np.sin(2 * np.pi * hz * t)
    return np.column_stack([x, x, x])


def test_accelerometer_sensitivity_error_scales_readings_and_daq_clips_and_quantizes():
    x = _sine_g(1.0)
    ref = _accel().measure(x)[5000:]
    off = _accel(sensitivity_error_percent=5.0).measure(x)[5000:]
    rms = lambda y: float(np.sqrt(np.mean(y[:, 0] ** 2)))  # noqa: E731
    assert rms(off) / rms(ref) == pytest.approx(1.05, rel=1e-4)
    # 1000 mV/g into +-10 V: the DAQ clips at 10 g, below the sensor's 50 g range
    big = _accel(sensitivity_mv_per_g=1000.0).measure(_sine_g(20.0))
    assert np.max(np.abs(big)) == pytest.approx(10.0 * 9.80665, rel=1e-6)
    # an 8-bit DAQ: readings sit on its steps (20 V / 256 = 78 mV = 0.78 g at 100 mV/g)
    coarse = _accel(daq_bits=8).measure(x)
    step_m_s2 = 20.0 / 256 / 0.1 * 9.80665
    assert np.allclose(coarse / step_m_s2, np.round(coarse / step_m_s2), atol=1e-9)
    assert len(np.unique(coarse[:, 0])) <= 2 * 1.1 / 0.78 + 3


def test_bad_accelerometer_field_names_field_value_and_range(tmp_path):
    from rv_sim_node.rig.config import load_rig_config

    f = tmp_path / "rig.yaml"
    f.write_text("sensors:\n  accelerometer:\n    sensitivity_mv_per_g: -3\n")
    with pytest.raises(ParameterError) as e:
        load_rig_config(f, load_reducer("seed002_rv"))
    msg = str(e.value)
    assert "sensitivity_mv_per_g" in msg and "-3" in msg


def test_example_rig_config_loads_and_reaches_the_sensors():
    from rv_sim_node.rig.config import load_rig_config

    red = load_reducer("rv40e_class")
    cfg = load_rig_config("examples/rig_config.yaml", red)
    assert cfg.sensors.accelerometer.sensitivity_error_percent == 2.0
    assert cfg.sensors.input_torque is not None  # left out: filled from the rating
    rig = Rig(red, config=cfg)
    assert rig.acc.true_v_per_m_s2 / (rig.acc.nominal_m_s2_per_v ** -1) == pytest.approx(1.02)


@pytest.mark.parametrize("seed", [-1, 2 ** 31, 1.5, True])
def test_a_noise_seed_out_of_its_range_is_refused_by_name(tmp_path, seed):
    """The sensors' noise seed, given to the rig (the library's `Rig(seed=)`, the CLI's --seed) or in a rig YAML:
    0..2^31 - 1, the sim node's parameter's range (a negative one reached numpy's generator: a ValueError
    traceback)."""
    from rv_sim_node.rig.config import SEED_MAX, default_rig_config, load_rig_config

    red = load_reducer("seed002_rv")
    with pytest.raises(ParameterError) as err:
        default_rig_config(red, seed=seed)
    assert err.value.problems[0].field == "seed" and f"0..{SEED_MAX}" in str(err.value)
    assert default_rig_config(red, seed=SEED_MAX).seed == SEED_MAX
    (tmp_path / "rig.yaml").write_text(f"seed: {seed}\n")
    with pytest.raises(ParameterError, match="seed"):
        load_rig_config(tmp_path / "rig.yaml", red)


@pytest.mark.parametrize("sensors, field, words", [
    ({"output_encoder": {"rate_hz": 5000.0}}, "sensors.output_encoder.rate_hz", ["5000", "input_encoder.rate_hz"]),
    ({"input_torque": {"range_nm": 20.0, "noise_rms_nm": 0.01, "rate_hz": 2000.0, "bandwidth_hz": 500.0},
      "output_torque": {"range_nm": 1236.0, "noise_rms_nm": 0.2}}, "sensors.output_torque.rate_hz", ["10000"]),
    ({"accelerometer": {"rate_hz": 12800.0}}, "sensors.accelerometer.bandwidth_hz", ["10000", "5760"]),
    ({"output_torque": {"range_nm": 1236.0, "noise_rms_nm": 0.2, "rate_hz": 2000.0}},
     "sensors.output_torque.bandwidth_hz", ["1000", "900"]),
])
def test_rig_config_ties_the_sensor_rates_together(tmp_path, sensors, field, words):
    """The encoders share a clock and a block stream, so do the torque flanges: a pair at two rates is refused (it
    was silently sampled at the input channel's rate); an accelerometer whose anti-alias filter lies above 0.45 x its
    rate is refused (its filter was dropped and the samples aliased)."""
    import yaml

    from rv_sim_node.rig.config import load_rig_config

    f = tmp_path / "rig.yaml"
    f.write_text(yaml.safe_dump({"sensors": sensors}))
    with pytest.raises(ParameterError) as e:
        load_rig_config(f, load_reducer("seed002_rv"))
    assert len(e.value.problems) == 1 and e.value.problems[0].field == field, str(e.value)
    assert all(w in str(e.value) for w in words), str(e.value)


def test_rig_config_rates_reach_the_streams_and_a_missing_flange_takes_the_others():
    import dataclasses

    from rv_sim_node.rig.config import RigConfig, SensorsConfig, TorqueSensorConfig

    red = load_reducer("seed002_rv")
    out_tq = TorqueSensorConfig(range_nm=1236.0, noise_rms_nm=0.2, rate_hz=5000.0)
    acc = dataclasses.replace(SensorsConfig().accelerometer, rate_hz=12800.0, bandwidth_hz=5000.0)
    rig = Rig(red, load_program("seed002_run"),
              config=RigConfig(sensors=SensorsConfig(output_torque=out_tq, accelerometer=acc)))
    assert rig.config.sensors.input_torque.rate_hz == 5000.0 and rig.config.sensors.input_torque.bandwidth_hz == 1000
    period = {b.stream: b.period_s for group in rig.blocks(0.01, duration_s=0.02) for b in group}
    assert period == pytest.approx({"encoders": 1e-4, "torque": 2e-4, "accel": 1 / 12800.0, "temperature": 0.1})
    # built in code, a config meets the same rules as a file's
    bad = SensorsConfig(accelerometer=dataclasses.replace(acc, bandwidth_hz=6000.0))
    with pytest.raises(ParameterError, match="accelerometer.bandwidth_hz = 6000"):
        Rig(red, config=RigConfig(sensors=bad))


def test_rig_step_resolves_the_stiffness_harmonics_of_its_program_and_rated_speed():
    """The rig plans its step for the highest input speed its program commands, or the rated input speed if that is
    higher (it obeys commands after the program): seed002_rv's run-up to 2000 rpm resolves 5 x 320 Hz x 2000/1215
    (h = 100/3 us at the 10 kHz encoders), its seed002_run (1215 rpm) keeps the torsional band (50 us), and
    seed000_prvt without a program resolves its internal mesh's harmonics at rated speed (3.9 kHz: 25 us)."""
    from rv_sim_node.rig.program import segments, top_input_speed_rad_s

    red = load_reducer("seed002_rv")
    runup = load_program("runup")
    assert top_input_speed_rad_s(segments(runup, red.rated.torque_nm, 81.0)) == pytest.approx(2000 * math.pi / 30)
    rig = Rig(red, runup)
    assert rig.plan.resolved_hz == pytest.approx(5 * 320.0 * 2000.0 / 1215.0)
    assert rig.h == pytest.approx(1e-4 / 3)
    assert Rig(red, load_program("seed002_run")).h == pytest.approx(50e-6)
    prvt = Rig(load_reducer("seed000_prvt"))
    assert prvt.plan.resolved_hz == pytest.approx(3900.0) and prvt.h == pytest.approx(25e-6)
