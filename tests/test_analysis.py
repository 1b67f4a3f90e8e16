"""The analysis library on synthetic signals with known answers, and live (streaming) against batch."""

import dataclasses
import math

import numpy as np
import pytest

from rv_analysis.figures import STEADY_LOAD_FRACTION, ReducerInfo, analyze
from rv_analysis.signals import NoOverlapError, align, assemble, lowpass, steady_tail_start
from rv_analysis.spectra import amplitude_spectrum, order_spectrum
from rv_analysis.stiffness import dynamic_stiffness, hysteresis_figures, lost_motion_at_positions
from rv_analysis.streaming import StreamingFigures
from rv_analysis.te import transmission_error
from rv_analysis.vibration import iso_zone, vibration_figures
from rv_msgs_py.blocks import SampleBlock
from rv_msgs_py.units import RAD_PER_ARCMIN, RAD_PER_ARCSEC

RATIO = 81.0


def test_linear_spring_plus_noise_gives_k_within_half_percent():
    rng = np.random.default_rng(1)
    k_true = 110.0  # Nm/arcmin
    t = np.arange(20000) / 1e4
    torque = 200.0 + 150.0 * np.sin(2 * np.pi * 3 * t)
    twist = torque / k_true * RAD_PER_ARCMIN + rng.normal(0, 0.002 * RAD_PER_ARCMIN, t.size)
    theta_in = 100.0 * t
    theta_out = theta_in / RATIO - twist
    r = dynamic_stiffness(torque, theta_in, theta_out, RATIO, t)
    assert r.valid
    assert r.slope_nm_per_arcmin == pytest.approx(k_true, rel=0.005)
    assert r.mean_nm_per_arcmin == pytest.approx(k_true, rel=0.005)


def test_unloaded_samples_are_left_out_of_the_dynamic_stiffness():
    """A run that starts unloaded (seed002_run's first 0.1 s): the torque reading is sensor noise and the twist
    encoder noise, unrelated, and eq. (8) spikes; below the torque floor those samples are left out, and said so."""
    rng = np.random.default_rng(2)
    k_true, lost_motion_arcmin = 110.0, 0.2
    t = np.arange(20000) / 1e4
    unloaded = t < 0.5
    torque = np.where(unloaded, rng.normal(0.0, 2.0, t.size), 412.0)
    twist = np.where(unloaded, 0.0, 412.0 / k_true + lost_motion_arcmin) * RAD_PER_ARCMIN
    twist += rng.normal(0, 0.002 * RAD_PER_ARCMIN, t.size)
    theta_in = 100.0 * t
    theta_out = theta_in / RATIO - twist
    raw = dynamic_stiffness(torque, theta_in, theta_out, RATIO, t)
    floored = dynamic_stiffness(torque, theta_in, theta_out, RATIO, t, min_torque_nm=41.2)
    assert raw.peak_to_peak_nm_per_arcmin > 1000.0  # what the floor is for
    assert floored.valid and floored.samples == 15000
    assert "5000 low-load sample(s) left out" in floored.reason
    k_loaded = 412.0 / (412.0 / k_true + lost_motion_arcmin)
    assert floored.mean_nm_per_arcmin == pytest.approx(k_loaded, rel=1e-3)
    assert floored.peak_to_peak_nm_per_arcmin < 1.0
    none_loaded = dynamic_stiffness(torque[:5000], theta_in[:5000], theta_out[:5000], RATIO, t[:5000],
                                    min_torque_nm=41.2)
    assert not none_loaded.valid and "|torque| >= 41.2" in none_loaded.reason


def test_lowpass_passes_the_band_stops_above_and_starts_without_a_step():
    fs = 10000.0
    t = np.arange(5000) / fs
    slow, fast = np.sin(2 * np.pi * 5.0 * t), np.sin(2 * np.pi * 1500.0 * t)
    y = lowpass(300.0 + slow + fast, fs, 50.0)
    assert abs(y[0] - 300.0) < 1e-9  # steady start at the first sample's value: no start-up step
    late = t > 0.1
    # 4th-order Butterworth: 1500 Hz at 50 Hz cut-off is attenuated by (1500/50)^4 ~ 8e5
    assert np.ptp((y - 300.0)[late]) == pytest.approx(2.0, rel=0.01)
    resid = y[late] - 300.0 - lowpass(slow, fs, 50.0)[late]
    assert np.max(np.abs(resid)) < 1e-5
    for bad in (0.0, -1.0, 5000.0, math.nan):
        with pytest.raises(ValueError, match="cut-off"):
            lowpass(t, fs, bad)


def test_lowpass_stiffness_keeps_the_slow_ripple_and_drops_the_vibration():
    """A constant stiffness with a 10 Hz load-sharing ripple of 1 %, under a mesh vibration that swings torque and
    twist out of phase (what seed000_prvt does near its resonance): eq. (8) sample by sample is the vibration; below
    50 Hz it is the stiffness and its ripple."""
    fs = 10000.0
    t = np.arange(4000) / fs
    k = 232.0 * (1.0 + 0.005 * np.sin(2 * np.pi * 10.0 * t))  # Nm/arcmin
    torque = 300.0 + 200.0 * np.sin(2 * np.pi * 1560.0 * t)
    twist = (300.0 / k + 0.8 * np.sin(2 * np.pi * 1560.0 * t + 2.0)) * RAD_PER_ARCMIN
    theta_in = 127.0 * t
    theta_out = theta_in / RATIO - twist
    raw = dynamic_stiffness(torque, theta_in, theta_out, RATIO, t, settle_s=0.1)
    slow = dynamic_stiffness(torque, theta_in, theta_out, RATIO, t, lowpass_hz=50.0, settle_s=0.1)
    assert raw.peak_to_peak_nm_per_arcmin > 100.0
    assert slow.valid and slow.samples == 3000 and slow.t_start_s == pytest.approx(0.1)
    assert slow.mean_nm_per_arcmin == pytest.approx(232.0, rel=2e-3)
    assert slow.peak_to_peak_nm_per_arcmin == pytest.approx(0.01 * 232.0, rel=0.05)
    torque[2000] = math.nan
    gap = dynamic_stiffness(torque, theta_in, theta_out, RATIO, t, lowpass_hz=50.0)
    assert not gap.valid and "without gaps" in gap.reason
    with pytest.raises(ValueError, match="uniformly"):
        dynamic_stiffness(torque, theta_in, theta_out, RATIO, t ** 2, lowpass_hz=50.0)


def _loop(k: float, lm: float, width: float, rated: float = 412.0, n: int = 40000):
    """Torque cycle 0 -> +rated -> 0 -> -rated -> 0; twist = T/k + sign-smooth lost motion + hysteresis width."""
    x = np.arange(n) / n
    tri = np.where(x < 0.25, 4 * x, np.where(x < 0.75, 2 - 4 * x, 4 * x - 4))
    torque = rated * tri
    rising = np.gradient(torque) > 0
    # mid-curve: T/k + lm/2 * tanh(T / T0), with T0 small so that it has saturated at +-3 % rated
    mid = torque / k + 0.5 * lm * np.tanh(torque / (0.005 * rated))
    twist = mid + np.where(rising, -0.5 * width, 0.5 * width)
    return torque, twist * RAD_PER_ARCMIN


def test_synthetic_hysteresis_loop_gives_rigidity_and_lost_motion_within_one_percent():
    k, lm, width = 115.0, 0.45, 0.05
    torque, twist = _loop(k, lm, width)
    r = hysteresis_figures(torque, twist, 412.0)
    assert r.valid, r.reason
    assert r.rigidity_nm_per_arcmin == pytest.approx(k, rel=0.01)
    expected_lm = lm * np.tanh(0.03 / 0.005) + 2 * 0.03 * 412 / k
    assert r.lost_motion_arcmin == pytest.approx(expected_lm, rel=0.01)
    assert r.hysteresis_loss_arcmin == pytest.approx(width, rel=0.01)
    assert r.k3_nm_per_arcmin == pytest.approx(k, rel=0.01)


LOST_MOTION_TEST_LMS = (0.40, 0.45, 0.52)  # arcmin, per position


def _lost_motion_test(fs=1000.0, rated=412.0, k=115.0):
    """A lost-motion test as the lost_motion program runs it: at three output positions the input is clamped and
    the output torque cycles through +-5 % of rated, each position with its own lost motion; between them the output
    turns on by 90 deg (input at 400 rpm), and a last clamped stretch only holds a constant 10 % load. (t, theta_in,
    theta_out, torque_out)."""
    parts_t, parts_in, parts_tw, parts_tq = [], [], [], []
    t0, th_in = 0.0, 0.0
    for i, lm in enumerate(LOST_MOTION_TEST_LMS + (None,)):
        n = int(4 * fs)
        if lm is None:  # clamped under a constant 10 % load
            tq = np.full(n, 0.1 * rated)
            tw = tq / k + 0.5 * 0.45
        else:
            tq, tw_rad = _loop(k, lm, 0.01, rated=0.05 * rated, n=n)
            tw = tw_rad / RAD_PER_ARCMIN
        parts_t.append(t0 + np.arange(n) / fs)
        parts_in.append(np.full(n, th_in))
        parts_tw.append(tw)
        parts_tq.append(tq)
        t0 += n / fs
        if i < len(LOST_MOTION_TEST_LMS):  # turn the output on by 90 deg: 81 x 90 deg of input at 400 rpm
            move = RATIO * math.pi / 2
            m = int(round(move / (400 * 2 * math.pi / 60) * fs))
            parts_t.append(t0 + np.arange(m) / fs)
            parts_in.append(th_in + move * np.arange(1, m + 1) / m)
            parts_tw.append(np.full(m, 0.5 * 0.45))
            parts_tq.append(np.zeros(m))
            t0 += m / fs
            th_in += move
    t, th_in_all, tw, tq = (np.concatenate(x) for x in (parts_t, parts_in, parts_tw, parts_tq))
    return t, th_in_all, th_in_all / RATIO - tw * RAD_PER_ARCMIN, tq


def test_lost_motion_at_each_clamped_position_and_nothing_where_the_load_only_holds():
    """Each clamped torque cycle gives its position's lost motion, the mid-curve's at +-3 % of rated; the clamped
    stretch under a constant load gives none, and neither a run at speed nor a cycle inside the band does."""
    rated, k = 412.0, 115.0
    t, th_in, th_out, tq = _lost_motion_test(rated=rated, k=k)
    r = lost_motion_at_positions(t, th_in, th_out, tq, RATIO, rated)
    assert r is not None and r.valid and len(r.positions) == 3, r
    for p, lm, deg in zip(r.positions, LOST_MOTION_TEST_LMS, (0.0, 90.0, 180.0)):
        expected = lm * np.tanh(0.03 / 0.005 / 0.05) + 2 * 0.03 * rated / k  # _loop's mid-curve at +-3 % rated
        assert p.lost_motion_arcmin == pytest.approx(expected, rel=0.01)
        assert (p.output_position_deg - deg + 180.0) % 360.0 - 180.0 == pytest.approx(0.0, abs=0.05)
        assert p.hysteresis_loss_arcmin == pytest.approx(0.01, rel=0.05)
    assert r.lost_motion_max_arcmin == max(p.lost_motion_arcmin for p in r.positions)
    assert r.lost_motion_min_arcmin < r.lost_motion_mean_arcmin < r.lost_motion_max_arcmin
    assert np.sum(np.isnan(r.loop_torque_nm)) == 3 and len(r.loop_torque_nm) == len(r.loop_twist_arcmin)
    # no clamped cycle reaching the band: no result (a run at speed; a cycle through +-2 % only)
    assert lost_motion_at_positions(t, 100.0 * t, 100.0 * t / RATIO, tq, RATIO, rated) is None
    assert lost_motion_at_positions(t, th_in, th_out, tq * 0.4, RATIO, rated) is None
    # a NaN inside a cycle drops that cycle (its halves hold neither loop whole), not misreads it
    holed_in, holed_tq = th_in.copy(), tq.copy()
    holed_in[2000] = holed_tq[2000] = np.nan
    for holed in (lost_motion_at_positions(t, holed_in, th_out, tq, RATIO, rated),
                  lost_motion_at_positions(t, th_in, th_out, holed_tq, RATIO, rated)):
        assert [p.lost_motion_arcmin for p in holed.positions] == [p.lost_motion_arcmin for p in r.positions[1:]]


def test_live_lost_motion_equals_batch_on_the_same_window():
    """The live analysis with a window that holds the whole test finds the same positions as the batch."""
    t, th_in, th_out, tq = _lost_motion_test()
    fs = 1000.0
    blocks = _blocks("encoders", ("input_angle_rad", "output_angle_rad"), np.column_stack([th_in, th_out]), fs) + \
        _blocks("torque", ("input_torque_nm", "output_torque_nm"), np.column_stack([tq / RATIO, tq]), fs)
    live = StreamingFigures(INFO, window_s=60.0)
    for b in sorted(blocks, key=lambda b: (b.t0_s, b.stream)):
        live.update(b)
    a, b = live.result().lost_motion, analyze(_by_stream(blocks), INFO, t_range=live.window()).lost_motion
    assert a is not None and b is not None and len(a.positions) == len(b.positions) == 3
    assert [p.lost_motion_arcmin for p in a.positions] == pytest.approx([p.lost_motion_arcmin for p in b.positions],
                                                                        rel=1e-12)
    # on /rv/figures: the family with its max, mean, min, and each position's angle and lost motion
    pytest.importorskip("diagnostic_msgs")
    from rv_msgs_py.codec import diagnostics_to_figures, figures_to_diagnostics

    fig = diagnostics_to_figures(figures_to_diagnostics(1.0, live.result().to_dict()))["lost_motion"]
    assert float(fig["lost_motion_max_arcmin"]) == a.lost_motion_max_arcmin
    pairs = [x.split(": ") for x in fig["positions"].split("; ")]
    assert [float(d) for d, _ in pairs] == pytest.approx([p.output_position_deg for p in a.positions], rel=1e-5)
    assert [float(m) for _, m in pairs] == pytest.approx([p.lost_motion_arcmin for p in a.positions], rel=1e-5)


def test_hysteresis_refuses_cycle_not_reaching_rated_and_nan():
    torque, twist = _loop(115.0, 0.45, 0.0, rated=200.0)
    assert not hysteresis_figures(torque, twist, 412.0).valid
    torque, twist = _loop(115.0, 0.45, 0.0)
    twist[100] = np.nan
    r = hysteresis_figures(torque, twist, 412.0)
    assert not r.valid and "NaN" in r.reason


def test_sine_rms_exact_and_spectral_peak_at_frequency_and_order():
    fs = 10000.0
    t = np.arange(100000) / fs  # 10 s
    amp_arcsec, f0 = 2.0, 40.0
    w_in = 2 * np.pi * 1215 / 60
    theta_in = w_in * t
    theta_out = theta_in / RATIO + amp_arcsec * RAD_PER_ARCSEC * np.sin(2 * np.pi * f0 * t)
    r = transmission_error(t, theta_in, theta_out, RATIO)
    assert r.rms_arcsec == pytest.approx(amp_arcsec / math.sqrt(2), rel=1e-6)
    assert r.peak_to_peak_arcsec == pytest.approx(2 * amp_arcsec, rel=1e-4)
    top = max(r.peaks, key=lambda p: p.amplitude)
    assert top.frequency == pytest.approx(f0, abs=0.11)
    assert top.amplitude == pytest.approx(amp_arcsec, rel=0.01)
    f_out = w_in / RATIO / (2 * np.pi)
    top_o = max(r.order_peaks, key=lambda p: p.amplitude)
    assert top_o.frequency == pytest.approx(f0 / f_out, rel=0.01)


def test_no_te_with_the_shafts_at_rest():
    """A loaded reducer at rest (a program that ends holding its position under load): theta_out - theta_in / i is
    its constant twist plus vibration and noise, which is no TE; with the input turning a quarter revolution it is."""
    fs = 10000.0
    t = np.arange(2000) / fs
    ripple = 0.2 * RAD_PER_ARCSEC * np.sin(2 * np.pi * 170.0 * t)
    twist = 0.3 * RAD_PER_ARCMIN
    rest = transmission_error(t, np.full_like(t, 1.0), 1.0 / RATIO - twist + ripple, RATIO)
    assert not rest.valid and "TE needs the shafts turning" in rest.reason and math.isnan(rest.peak_to_peak_arcsec)
    theta_in = 1.0 + 0.52 * math.pi * t / t[-1]  # 94 deg of input
    turning = transmission_error(t, theta_in, theta_in / RATIO - twist + ripple, RATIO)
    assert turning.valid and turning.peak_to_peak_arcsec == pytest.approx(0.4, rel=1e-3)


def test_amplitude_spectrum_and_order_spectrum_of_a_sine():
    fs = 2000.0
    t = np.arange(20000) / fs
    f, a = amplitude_spectrum(3.0 * np.sin(2 * np.pi * 50 * t), fs)
    assert f[np.argmax(a)] == pytest.approx(50.0, abs=0.1) and a.max() == pytest.approx(3.0, rel=1e-3)
    angle = 2 * np.pi * 5 * t  # 5 rev/s shaft: 50 Hz is order 10
    o, oa = order_spectrum(np.sin(2 * np.pi * 50 * t), angle)
    assert o[np.argmax(oa)] == pytest.approx(10.0, abs=0.05)


def test_vibration_rms_exact_for_a_sine_and_iso_zone():
    fs = 25600.0
    t = np.arange(int(fs * 4)) / fs
    a = 2.0 * np.sin(2 * np.pi * 400.0 * t)
    r = vibration_figures(a, fs)
    assert r.rms_m_s2 == pytest.approx(2.0 / math.sqrt(2), rel=1e-6)
    assert r.crest_factor == pytest.approx(math.sqrt(2), rel=1e-2)
    assert r.kurtosis == pytest.approx(1.5, rel=1e-2)
    v = 2.0 / (2 * np.pi * 400.0) / math.sqrt(2) * 1e3
    assert r.velocity_rms_mm_s == pytest.approx(v, rel=1e-6)
    assert iso_zone(0.5) == "A" and iso_zone(1.0) == "B" and iso_zone(3.0) == "C" and iso_zone(9.0) == "D"


def _blocks(stream, channels, data, rate, block=100, t0=0.0):
    out = []
    for k in range(0, len(data), block):
        out.append(SampleBlock(stream, t0 + k / rate, 1.0 / rate, k, channels, ("x",) * len(channels),
                               data[k:k + block]))
    return out


def test_gaps_duplicates_nan_reported():
    data = np.arange(1000.0)[:, None]
    blocks = _blocks("s", ("v",), data, 1000.0)
    blocks = blocks[:3] + blocks[4:] + [blocks[5]]  # lose block 3, duplicate block 5
    nan_block = blocks[6]
    d = nan_block.data.copy()
    d[10, 0] = np.nan
    blocks[6] = SampleBlock(nan_block.stream, nan_block.t0_s, nan_block.period_s, nan_block.seq0,
                            nan_block.channels, nan_block.units, d)
    s = assemble(blocks)
    assert len(s.report.gaps) == 1 and s.report.gaps[0].missing == 100 and s.report.gaps[0].after_seq == 299
    assert s.report.duplicates == 100
    assert s.report.nan_samples == 1
    al = align({"s": s})
    assert not al.valid[(al.t_s > 0.3) & (al.t_s < 0.399)].any()  # no interpolation across the gap
    assert al.valid[(al.t_s > 0.1) & (al.t_s < 0.29)].all()


def test_sequence_tracker_counts_loss_duplicates_and_new_runs_per_stream():
    """The accounting the analysis node, the recorder and the live figures share: a gap's missing samples, a resent
    block as a duplicate (no loss, and the next block is not counted twice), numbers going back to the run's start
    as a new run (no loss across it, the new run's gaps counted again), each stream on its own."""
    from rv_msgs_py.blocks import SequenceStep, SequenceTracker

    tr = SequenceTracker()
    steps = [tr.step("enc", s0, 100) for s0 in (0, 100, 250, 150, 350)]
    assert steps == [SequenceStep(), SequenceStep(), SequenceStep(missing=50), SequenceStep(duplicate=True),
                     SequenceStep()]
    assert tr.step("acc", 7, 256) == SequenceStep()  # another stream's first block: nothing to compare
    assert tr.step("enc", 0, 100) == SequenceStep(restart=True)  # the sim's reset
    assert tr.step("enc", 300, 100) == SequenceStep(missing=200)
    assert tr.step("enc", 500, 1) == SequenceStep(missing=100)  # a single sample counts as one
    assert tr.step("acc", 263, 256) == SequenceStep()
    assert tr.streams == ["enc", "acc"]


def test_restarted_sequence_numbers_make_runs_and_the_last_is_assembled():
    """After the sim's reset (or a driver's restart, a looped replay) a stream's sequence numbers start again: its
    runs' samples were sorted together by sequence number, each duplicate of the other. Now the blocks split into
    runs where the numbers go back to or before the run's first; the last run is assembled and the earlier ones
    counted. A block going back less (a resent block) stays a duplicate in its run."""
    from rv_analysis.signals import runs_of
    from rv_msgs_py.blocks import starts_new_run

    first = _blocks("s", ("v",), np.arange(500.0)[:, None], 1000.0)
    second = _blocks("s", ("v",), -np.arange(300.0)[:, None], 1000.0, t0=2.0)
    assert [len(r) for r in runs_of(first + second)] == [5, 3]
    assert not starts_new_run(None, 0) and starts_new_run(0, 0) and not starts_new_run(0, 300)
    s = assemble(first + second)
    assert s.report.earlier_runs == 1 and s.report.earlier_run_samples == 500 and s.report.duplicates == 0
    assert np.array_equal(s.data[:, 0], -np.arange(300.0)) and s.t_s[0] == 2.0
    resent = assemble(first + [first[2]])
    assert resent.report.earlier_runs == 0 and resent.report.duplicates == 100 and len(resent.seq) == 500
    # live: the window holds the new run alone, with the same figures as the same run on its own
    blocks = _rig_like_blocks(1.0)
    live, alone = StreamingFigures(INFO, window_s=5.0), StreamingFigures(INFO, window_s=5.0)
    again = [dataclasses.replace(b, t0_s=b.t0_s + 3.0) for b in blocks]
    assert not any(live.update(b) for b in blocks)
    assert [live.update(b) for b in again].count(True) == len({b.stream for b in blocks})
    for b in again:
        alone.update(b)
    a, b = live.result(), alone.result()
    assert a.stiffness.mean_nm_per_arcmin == b.stiffness.mean_nm_per_arcmin
    assert a.angle_tare == b.angle_tare and a.te.peak_to_peak_arcsec == b.te.peak_to_peak_arcsec
    # offline, both runs in one list: the last one's figures, the first counted
    both = analyze(_by_stream(blocks + again), INFO)
    assert both.stiffness.mean_nm_per_arcmin == pytest.approx(
        analyze(_by_stream(again), INFO).stiffness.mean_nm_per_arcmin, rel=1e-12)
    assert all(r.earlier_runs == 1 for r in both.streams.values())


def _rig_like_blocks(seconds=2.0, nan_at=None, load_nm=None):
    """1215 rpm, 412 N.m (or load_nm(t)) on a 115 N.m/arcmin reducer whose TE is a 320 Hz line of 1 arcsec p-p."""
    fs_e, fs_a = 10000.0, 25600.0
    te_e = np.arange(int(seconds * fs_e)) / fs_e
    w = 2 * np.pi * 1215 / 60
    th_in = w * te_e
    load = np.full_like(te_e, 412.0) if load_nm is None else load_nm(te_e)
    th_out = th_in / RATIO - (load / 115) * RAD_PER_ARCMIN + 0.5 * RAD_PER_ARCSEC * np.sin(2 * np.pi * 320 * te_e)
    enc = np.column_stack([th_in, th_out])
    tq = np.column_stack([load / RATIO, load + np.sin(2 * np.pi * 320 * te_e)])
    if nan_at is not None:
        tq[nan_at, 1] = np.nan
    ta = np.arange(int(seconds * fs_a)) / fs_a
    acc = np.column_stack([np.zeros_like(ta), 0.1 * np.sin(2 * np.pi * 640 * ta), np.zeros_like(ta)])
    return (_blocks("encoders", ("input_angle_rad", "output_angle_rad"), enc, fs_e, 500)
            + _blocks("torque", ("input_torque_nm", "output_torque_nm"), tq, fs_e, 500)
            + _blocks("accel", ("housing_accel_x_m_s2", "housing_accel_y_m_s2", "housing_accel_z_m_s2"), acc, fs_a,
                      1280))


INFO = ReducerInfo(RATIO, 412.0, (16, 32, 40, 39))


def _by_stream(blocks):
    out = {}
    for b in blocks:
        out.setdefault(b.stream, []).append(b)
    return out


def test_streaming_equals_batch_on_the_same_window():
    blocks = _rig_like_blocks()
    live = StreamingFigures(INFO, window_s=0.5)
    for b in sorted(blocks, key=lambda b: b.t0_s):
        live.update(b)
    res_live = live.result()
    res_batch = analyze(_by_stream(blocks), INFO, t_range=live.window())
    for sec, keys in (("stiffness", ("mean_nm_per_arcmin", "peak_to_peak_nm_per_arcmin")),
                      ("te", ("peak_to_peak_arcsec", "rms_arcsec")),
                      ("vibration", ("rms_m_s2", "velocity_rms_mm_s", "kurtosis"))):
        for k in keys:
            a, b = getattr(getattr(res_live, sec), k), getattr(getattr(res_batch, sec), k)
            assert a == pytest.approx(b, rel=1e-9), (sec, k)
    assert res_live.stiffness.mean_nm_per_arcmin == pytest.approx(115.0, rel=1e-3)
    labels = [p.label for p in res_live.te.peaks]
    assert "first_stage_mesh_hz" in labels


def test_live_figures_before_the_first_encoder_block_span_the_other_streams():
    """The analysis node's figures timer can fire when the accelerometer's and the torque flanges' first blocks have
    come in but not the encoders' (blocks of different streams arrive in any order): the report then spans what the
    streams it has hold, so that its figures can be stamped (a NaN time crashed the node's timer)."""
    from rv_msgs_py.codec import figures_to_diagnostics

    blocks = [b for b in _rig_like_blocks(0.2) if b.stream != "encoders"]
    live = StreamingFigures(INFO, window_s=0.5)
    for b in sorted(blocks, key=lambda b: b.t0_s):
        live.update(b)
    rep = live.result()
    accel = [b for b in blocks if b.stream == "accel"]
    # the live window ends at the newest sample every stream has: the torque flanges' last one here
    last_s = min(max(b.t0_s + (b.n - 1) * b.period_s for b in blocks if b.stream == s) for s in ("torque", "accel"))
    assert last_s == live.window()[1] == pytest.approx(0.1999)
    assert rep.t_start_s == 0.0 and rep.t_end_s == last_s
    assert rep.stiffness is None and rep.te is None and "encoders.input_angle_rad, encoders.output_angle_rad" in \
        rep.missing_channels
    assert rep.vibration is not None and rep.vibration.rms_m_s2 == pytest.approx(0.1 / math.sqrt(2), rel=1e-2)
    msg = figures_to_diagnostics(rep.t_end_s, rep.to_dict())
    assert (msg.header.stamp.sec, msg.header.stamp.nanosec) == (0, round(last_s * 1e9))
    assert [st.name for st in msg.status][:1] == ["rv_analysis/vibration"]
    window = analyze(_by_stream(accel), INFO, t_range=(0.05, 0.1))  # a window: the samples inside it
    assert window.t_start_s == pytest.approx(0.05, abs=1 / 25600)
    assert window.t_end_s == pytest.approx(0.1, abs=1 / 25600)
    assert math.isnan(analyze(_by_stream(accel), INFO, t_range=(5.0, 6.0)).t_end_s)  # no samples: no span


def test_encoders_and_torque_that_share_no_time_in_the_window_leave_the_other_figures_standing():
    """A window after the encoders' last sample (or encoder and torque blocks from different stretches of time):
    align() raises NoOverlapError, which analyze() turns into a missing-figures note, and the accelerometer's
    figures are still computed (the whole analysis raised before)."""
    blocks = _by_stream(_rig_like_blocks(0.4))
    late_accel = [dataclasses.replace(b, t0_s=b.t0_s + 1.0) for b in blocks["accel"]]
    rep = analyze({"encoders": blocks["encoders"], "torque": blocks["torque"], "accel": blocks["accel"] + late_accel},
                  INFO, t_range=(1.0, 1.4))
    assert rep.stiffness is None and rep.te is None and rep.efficiency is None
    assert "encoders and torque: the streams do not overlap in time within the window (no stiffness, TE or " \
           "efficiency)" in rep.missing_channels
    assert rep.vibration is not None and rep.vibration.rms_m_s2 == pytest.approx(0.1 / math.sqrt(2), rel=1e-2)
    later_torque = [dataclasses.replace(b, t0_s=b.t0_s + 5.0) for b in blocks["torque"]]
    with pytest.raises(NoOverlapError, match="do not overlap in time$"):
        align({"encoders": assemble(blocks["encoders"]), "torque": assemble(later_torque)})


def test_steady_tail_starts_after_the_last_excursion():
    t = np.arange(3000) / 1e4
    x = np.where(t < 0.1, 0.0, np.where(t < 0.2, 4120.0 * (t - 0.1), 412.0)) + 3.0 * np.sin(2 * np.pi * 320 * t)
    k = steady_tail_start(t, x, 8.24)  # 2 % of 412: the ripple averages out over 10 ms, the ramp does not
    assert 0.19 < t[k] < 0.2
    assert steady_tail_start(t, np.full_like(t, 412.0), 8.24) == 0
    x[-100] = np.nan
    assert steady_tail_start(t, x, 8.24) > len(t) - 100  # a NaN ends the stretch
    x[-1] = np.nan
    assert steady_tail_start(t, x, 8.24) == len(t)


def test_steady_tail_sees_through_a_strong_mesh_line():
    """seed000_prvt's output torque at 412 N.m carries a 111 N.m line at 1560 Hz: one 10 ms mean left a 5.8 N.m
    ripple (over the 0.2 % band of its 300 N.m rating, so that no TE was ever reported) and its one-sided end
    windows a 1.25 N.m offset; the twice-taken mean, judged up to its last whole window, finds the tail after the
    ramp. A load still changing at the end is still seen."""
    t = np.arange(8000) / 1e4
    ramp = np.where(t < 0.1, 0.0, np.where(t < 0.2, 4120.0 * (t - 0.1), 412.0))
    x = ramp + 111.0 * np.sin(2 * np.pi * 1560 * t + 0.3) + 33.0 * np.sin(2 * np.pi * 780 * t)
    k = steady_tail_start(t, x, 0.6)
    assert 0.2 <= t[k] < 0.23
    creeping = x + np.where(t > 0.7, 20.0 * (t - 0.7), 0.0)  # 2 N.m more over the last 0.1 s
    assert t[steady_tail_start(t, creeping, 0.6)] > 0.7


def test_te_is_taken_at_steady_load_not_through_a_load_ramp():
    """A 0 -> 412 N.m ramp at 0.1-0.3 s twists the output by 3.6 arcmin (216 arcsec), which is not TE: the TE
    comes from the steady tail, 1 arcsec p-p, labelled at the tail's speed; a load that never settles gives none."""
    ramp = _by_stream(_rig_like_blocks(1.0, load_nm=lambda t: 412.0 * np.clip((t - 0.1) / 0.2, 0.0, 1.0)))
    rep = analyze(ramp, INFO)
    assert rep.te.valid and "steady-load tail" in rep.te.reason
    assert 0.29 < rep.te.t_start_s < 0.31 and rep.te.t_end_s == pytest.approx(0.9999)
    # what the steady band lets through: at most its share of the rated twist
    residual_arcsec = STEADY_LOAD_FRACTION * 412.0 / 115.0 * 60.0
    assert 0.99 < rep.te.peak_to_peak_arcsec < 1.0 + residual_arcsec
    assert any(p.label == "first_stage_mesh_hz" for p in rep.te.peaks)
    cycling = _by_stream(_rig_like_blocks(1.0, load_nm=lambda t: 412.0 * np.sin(2 * np.pi * 2.0 * t)))
    rep = analyze(cycling, INFO)
    assert not rep.te.valid and "not steady" in rep.te.reason
    steady = analyze(_by_stream(_rig_like_blocks(1.0)), INFO)
    assert steady.te.valid and steady.te.reason == "" and steady.te.t_start_s == 0.0
    gap = analyze(_by_stream(_rig_like_blocks(1.0, nan_at=3000)), INFO)  # a NaN torque sample at 0.3 s
    assert not gap.te.valid and "gap or NaN" in gap.te.reason and gap.te.t_start_s > 0.3


def test_te_under_a_load_that_ripples_about_a_steady_mean_says_how_much():
    """A load machine that holds its mean but ripples about it (here 20 Hz, +-0.12 % of rated: cogging, its own
    controller) is steady enough for a TE: the 10 ms mean leaves the ripple in, and it used to give none ("not
    steady"), so that real rig data never got one. The mean is then judged over a 100 ms triangle, and the TE, taken
    after the load ramp, says how much the load ripples: its elastic twist is in the TE, and no more than that. A
    ripple beyond 1 % of rated peak to peak still gives no TE, saying why; a load that never settles neither."""
    def rippled(amplitude_fraction, ramp=True):
        def load(t):
            mean = 412.0 * np.clip((t - 0.1) / 0.2, 0.0, 1.0) if ramp else np.full_like(t, 412.0)
            return mean + amplitude_fraction * 412.0 * np.sin(2 * np.pi * 20.0 * t)
        return _by_stream(_rig_like_blocks(1.0, load_nm=load))

    rep = analyze(rippled(0.0012), INFO)
    assert rep.te.valid, rep.te.reason
    # the ripple as the 20 ms triangle leaves it (20 Hz at 0.875 of its amplitude): 0.21 % of rated
    assert "20 ms mean ripples 0.21% of rated peak to peak" in rep.te.reason
    assert "elastic twist is in the TE" in rep.te.reason
    assert 0.3 < rep.te.t_start_s < 0.42  # after the ramp (the 100 ms mean settles up to 0.1 s later)
    ripple_twist_pp_arcsec = 2 * 0.0012 * 412.0 / 115.0 * 60.0
    assert 1.0 < rep.te.peak_to_peak_arcsec < 1.0 + ripple_twist_pp_arcsec + 0.01
    assert rep.efficiency.valid and "ripples 0.21% of rated" in rep.efficiency.reason
    assert "elastic twist" not in rep.efficiency.reason
    # the same load without the ripple: the 10 ms judgement, as before
    plain = analyze(_by_stream(_rig_like_blocks(1.0, load_nm=lambda t: 412.0 * np.clip((t - 0.1) / 0.2, 0.0, 1.0))),
                    INFO)
    assert plain.te.valid and "ripples" not in plain.te.reason and plain.te.t_start_s < rep.te.t_start_s
    # steady throughout but for the ripple: the whole window, not the stretch after the ripple's last excursion
    # from the 10 ms band (wherever its phase at the end puts that)
    whole = analyze(rippled(0.0012, ramp=False), INFO)
    assert whole.te.valid and whole.te.t_start_s == 0.0
    assert whole.te.reason.startswith("TE over the whole window (output torque's 100 ms mean within +-0.2% of rated")
    assert any(abs(p.frequency - 20.0) < 1.5 for p in whole.te.peaks)  # the ripple's twist, seen for what it is
    too_much = analyze(rippled(0.006, ramp=False), INFO)  # 1.2 % of rated peak to peak, 1.05 % in the 20 ms mean
    assert not too_much.te.valid
    assert "ripples 1.05% of rated peak to peak there (at most 1%)" in too_much.te.reason
    assert not too_much.efficiency.valid and "(at most 1%)" in too_much.efficiency.reason


def _run_up_blocks(speed_rad_s, seconds=1.0, efficiency=0.85, j_in_kgm2=2e-3, load_nm=412.0, no_load_nm=0.0):
    """A drive that runs up along speed_rad_s(t) (the input's speed, rad/s) against a steady load: the input torque
    is the inertia's J dw/dt plus the load over the ratio and the efficiency (plus no_load_nm, a drag)."""
    fs = 10000.0
    t = np.arange(int(seconds * fs)) / fs
    w = speed_rad_s(t)
    th_in = np.concatenate([[0.0], np.cumsum(0.5 * (w[1:] + w[:-1]) / fs)])
    th_out = th_in / RATIO - (load_nm / 115) * RAD_PER_ARCMIN
    t_in = j_in_kgm2 * np.gradient(w, t) + load_nm / (RATIO * efficiency) + no_load_nm
    return _by_stream(_blocks("encoders", ("input_angle_rad", "output_angle_rad"), np.column_stack([th_in, th_out]),
                              fs, 500)
                      + _blocks("torque", ("input_torque_nm", "output_torque_nm"),
                                np.column_stack([t_in, np.full_like(t, load_nm)]), fs, 500))


def test_efficiency_and_speed_ripple_are_taken_at_steady_running_not_through_a_run_up():
    """A 0 -> 1215 rpm run-up over 0.2 s puts ~0.5 kJ into the drive's inertia, which over the whole window would
    read as a loss, and its speed change as a ripple of ~1: the figures come from the steady tail; a speed that never
    settles gives none."""
    top = 2 * np.pi * 1215 / 60
    run_up = _run_up_blocks(lambda t: top * np.clip(t / 0.2, 0.0, 1.0))
    rep = analyze(run_up, INFO)
    eff = rep.efficiency
    assert eff.valid and "steady running" in eff.reason
    assert 0.2 <= eff.t_start_s < 0.23
    assert eff.efficiency == pytest.approx(0.85, rel=1e-4)
    assert eff.input_speed_rpm == pytest.approx(1215.0, rel=1e-6)
    assert eff.input_speed_ripple < 1e-6
    steady = analyze(_run_up_blocks(lambda t: np.full_like(t, top)), INFO).efficiency
    assert steady.valid and steady.reason == "" and steady.t_start_s == 0.0
    assert steady.efficiency == pytest.approx(0.85, rel=1e-9)
    ramping = analyze(_run_up_blocks(lambda t: top * t), INFO).efficiency  # still speeding up at the end
    assert not ramping.valid and "no steady running" in ramping.reason and math.isnan(ramping.efficiency)
    clamped = analyze(_run_up_blocks(lambda t: np.zeros_like(t)), INFO).efficiency
    assert not clamped.valid and "no efficiency without rotation" in clamped.reason


def test_at_no_load_the_efficiency_gives_way_to_the_no_load_running_torque():
    """Steady running with the output unloaded: no efficiency (no output power to speak of), and the input torque
    along the input's turning is the no-load running torque, either way round; loaded, the flange torques' means are
    reported beside the efficiency and there is no no-load torque."""
    top = 2 * np.pi * 1215 / 60
    eff = analyze(_run_up_blocks(lambda t: np.full_like(t, top), load_nm=0.0, no_load_nm=0.06), INFO).efficiency
    assert not eff.valid and math.isnan(eff.efficiency) and "is the no-load running torque" in eff.reason, eff.reason
    assert eff.no_load_running_torque_nm == pytest.approx(0.06, rel=1e-9)
    assert eff.input_torque_mean_nm == pytest.approx(0.06, rel=1e-9) and eff.output_torque_mean_nm == 0.0
    assert eff.input_speed_rpm == pytest.approx(1215.0) and eff.units["no_load_running_torque_nm"] == "N.m"
    back = analyze(_run_up_blocks(lambda t: np.full_like(t, -top), load_nm=0.0, no_load_nm=-0.06), INFO).efficiency
    assert back.no_load_running_torque_nm == pytest.approx(0.06, rel=1e-9)
    loaded = analyze(_run_up_blocks(lambda t: np.full_like(t, top)), INFO).efficiency
    assert loaded.valid and math.isnan(loaded.no_load_running_torque_nm)
    assert loaded.output_torque_mean_nm == pytest.approx(412.0) and loaded.efficiency == pytest.approx(0.85)
    # the rule is efficiency_figures' own, given the rating (a sweep's cases call it directly): without one, a
    # ratio of powers, whatever it is
    from rv_analysis.efficiency import efficiency_figures

    b = _run_up_blocks(lambda t: np.full_like(t, top), load_nm=0.0, no_load_nm=0.06)
    enc, tq = (np.concatenate([x.data for x in b[k]]) for k in ("encoders", "torque"))
    t = np.arange(len(enc)) / 1e4
    direct = efficiency_figures(t, enc[:, 0], enc[:, 1], tq[:, 0], tq[:, 1], rated_torque_nm=412.0)
    assert math.isnan(direct.efficiency) and direct.no_load_running_torque_nm == pytest.approx(0.06, rel=1e-9)
    assert math.isnan(efficiency_figures(t, enc[:, 0], enc[:, 1], tq[:, 0], tq[:, 1]).no_load_running_torque_nm)


def test_nan_marks_the_window_invalid_and_missing_channels_reported():
    blocks = _rig_like_blocks(nan_at=5000)
    rep = analyze(_by_stream(blocks), INFO)
    assert not rep.stiffness.valid and "NaN" in rep.stiffness.reason
    assert math.isfinite(rep.stiffness.mean_nm_per_arcmin)  # the valid samples still give a figure
    no_acc = {k: v for k, v in _by_stream(_rig_like_blocks()).items() if k != "accel"}
    rep = analyze(no_acc, INFO)
    assert rep.vibration is None and "accel" in rep.missing_channels
    assert rep.to_json()


def test_json_safe_turns_every_non_finite_figure_into_null():
    import json

    from rv_analysis.results import dumps_strict, json_safe

    doc = {"a": np.float64("nan"), "b": [1.0, float("inf"), (np.int64(3), -np.inf)], "c": np.array([0.5, np.nan]),
           "d": {"e": np.bool_(True), "f": "nan"}}
    safe = json_safe(doc)
    assert safe == {"a": None, "b": [1.0, None, [3, None]], "c": [0.5, None], "d": {"e": True, "f": "nan"}}
    assert type(safe["b"][2][0]) is int and type(safe["d"]["e"]) is bool
    assert json.loads(dumps_strict(doc)) == safe  # and nothing left that allow_nan=False refuses


def test_a_line_takes_the_name_of_the_characteristic_frequency_it_lies_on():
    """seed002_run's TE line at 2528.1 Hz (1.7 Hz bins) was named "8x first-stage mesh - 1x crank rotation" (2550
    Hz) under a 1 % tolerance, which spans two of the crank sidebands 10 Hz apart: it lies on the third (2530 Hz)."""
    from rv_analysis.spectra import LABEL_REL_TOLERANCE, find_peaks, label_frequency

    chars = {"first_stage_mesh_hz": 320.0, "crank_rotation_hz": 10.0}
    tol = LABEL_REL_TOLERANCE * 2528.1
    assert label_frequency(2528.1, chars, tol) == "8x first_stage_mesh_hz - 3x crank_rotation"
    assert label_frequency(2559.0, chars, tol) == "8x first_stage_mesh_hz"
    assert label_frequency(2545.0, chars, 2.0) == ""  # between two sidebands: no name
    f = np.arange(0.0, 5000.0, 1.7)
    amp = np.where(np.abs(f - 2528.1) < 0.9, 1.0, 1e-4)
    assert [p.label for p in find_peaks(f, amp, chars)] == ["8x first_stage_mesh_hz - 3x crank_rotation"]


def test_the_live_figures_pace_themselves_so_that_the_blocks_keep_their_share():
    """A 10 s window's figures take ~0.9 s here: at the default 2 Hz they held the analysis node's one thread
    ~190 % of the time and the block callbacks fell behind. The figures now spend at most a quarter of the time."""
    from rv_analysis.streaming import FiguresPace

    pace = FiguresPace(0.5)
    assert pace.due(0.0) and not pace.took(0.0, 0.08)  # cheap figures: every tick
    assert pace.due(0.5) and pace.interval_s == 0.5
    assert pace.took(0.5, 0.93) and pace.interval_s == pytest.approx(3.72)
    ticks = [t for t in np.arange(1.0, 6.0, 0.5) if pace.due(t)]
    assert ticks[0] == pytest.approx(4.0)  # the first tick 3.72 s after the slow one began
    with pytest.raises(ValueError):
        FiguresPace(0.5, duty=0.0)


def test_vibration_of_a_live_window_drops_the_oldest_sample_to_a_fast_fft_length():
    """A 1 s live window at 25.6 kHz holds 25601 samples, a prime length whose FFTs took 12 ms against 0.6 ms: the
    figures drop the oldest samples down to a fast length when they are at most 0.1 % of the record."""
    fs = 25600.0
    t = np.arange(25601) / fs
    a = np.column_stack([np.zeros_like(t), 0.1 * np.sin(2 * np.pi * 640.0 * t), np.zeros_like(t)])
    r = vibration_figures(a, fs, 2.0)
    assert r.t_start_s == pytest.approx(2.0 + 1 / fs) and r.t_end_s == pytest.approx(3.0)
    assert r.rms_m_s2 == pytest.approx(0.1 / math.sqrt(2), rel=1e-6)
    short = vibration_figures(a[:1009], fs, 2.0)  # 1009 -> 1000 would drop 0.9 %: kept whole
    assert short.t_start_s == 2.0


@pytest.mark.parametrize("fs", [0.0, -5.0, float("nan"), float("inf")])
def test_the_functions_that_take_a_sample_rate_refuse_one_that_is_none_by_name(fs):
    """scipy.signal's way: an array and an explicit sample rate; one that is not finite and > 0 is a ValueError
    naming it (vibration_figures raised ZeroDivisionError at 0 Hz and "cannot convert float NaN to integer" at
    NaN)."""
    from rv_analysis.signals import lowpass
    from rv_analysis.spectra import amplitude_spectrum, welch_psd
    from rv_analysis.vibration import velocity_from_acceleration, vibration_figures

    x = np.sin(np.arange(1000) * 0.1)
    calls = [lambda: vibration_figures(x, fs), lambda: velocity_from_acceleration(x[:, None], fs, 10.0, 1000.0),
             lambda: amplitude_spectrum(x, fs), lambda: welch_psd(x, fs), lambda: lowpass(x, fs, 100.0)]
    for call in calls:
        with pytest.raises(ValueError, match=r"sample rate .* Hz: must be finite and > 0"):
            call()
