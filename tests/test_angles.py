"""Angle conditioning in the analysis pipeline: unwrapping single-turn encoders and taring at no load."""

import math

import numpy as np
import pytest

from rv_analysis.figures import ReducerInfo, analyze
from rv_analysis.signals import AngleTare, no_load_tare, unwrap_angle
from rv_analysis.streaming import StreamingFigures
from rv_msgs_py.blocks import SampleBlock
from rv_msgs_py.units import RAD_PER_ARCMIN, RAD_PER_ARCSEC

RATIO = 81.0
K_TRUE = 115.0  # Nm/arcmin
INFO = ReducerInfo(RATIO, 412.0, (16, 32, 40, 39))
TWO_PI = 2.0 * math.pi


def _blocks(stream, channels, data, rate, block=500):
    return [SampleBlock(stream, k / rate, 1.0 / rate, k, channels, ("x",) * len(channels), data[k:k + block])
            for k in range(0, len(data), block)]


def _loaded_run(seconds=1.0, zero_in=2.1, zero_out=-0.7, single_turn=True):
    """Input at 1215 rpm; no load for 0.3 s, a ramp to rated over 0.1 s, rated after. The output lags by the twist
    T / K_TRUE plus a 0.5 arcsec mesh ripple; the encoders read from arbitrary zeros, modulo 2 pi when single_turn."""
    fs = 10000.0
    t = np.arange(int(seconds * fs)) / fs
    th_in = 2 * np.pi * 1215 / 60 * t
    tq = 412.0 * np.clip((t - 0.3) / 0.1, 0.0, 1.0)
    th_out = th_in / RATIO - tq / K_TRUE * RAD_PER_ARCMIN + 0.5 * RAD_PER_ARCSEC * np.sin(2 * np.pi * 320 * t)
    enc = np.column_stack([th_in + zero_in, th_out + zero_out])
    if single_turn:
        enc = np.mod(enc, TWO_PI)
    torque = np.column_stack([tq / RATIO, tq])
    return {"encoders": _blocks("encoders", ("input_angle_rad", "output_angle_rad"), enc, fs),
            "torque": _blocks("torque", ("input_torque_nm", "output_torque_nm"), torque, fs)}


def test_unwrap_recovers_a_single_turn_encoder():
    t = np.arange(10000) / 10000.0
    theta = TWO_PI * 20.0 * t + 0.3
    assert np.max(np.abs(unwrap_angle(np.mod(theta, TWO_PI)) - theta + theta[0] - np.mod(theta[0], TWO_PI))) < 1e-9


def test_multi_turn_angle_passes_unchanged():
    theta = TWO_PI * 20.0 * np.arange(10000) / 10000.0
    assert np.array_equal(unwrap_angle(theta), theta)


def test_unwrap_across_a_nan_gap_keeps_the_hidden_turns():
    t = np.arange(10000) / 10000.0
    theta = TWO_PI * 20.0 * t
    wrapped = np.mod(theta, TWO_PI)
    wrapped[3000:3700] = np.nan  # 70 ms = 1.4 turns missing
    out = unwrap_angle(wrapped, t)
    assert np.isnan(out[3000:3700]).all()
    ok = np.isfinite(out)
    assert np.max(np.abs(out[ok] - theta[ok])) < 1e-9


def test_no_load_tare_zeroes_the_mean_twist_over_the_opening_no_load_run():
    th_in = np.array([5.0, 5.1, 5.2, 5.3, 5.4])
    th_out = np.array([1.0, 1.0 + 0.1 / RATIO, 1.0 + 0.2 / RATIO, 0.5, 0.6])
    tq = np.array([0.0, 1.0, -1.0, 400.0, 0.0])  # the later zero (a reversal) is no tare
    t = 0.1 * np.arange(5)
    tare = no_load_tare(th_in, th_out, tq, RATIO, 412.0, t)
    assert tare.tared and tare.complete and "3 samples" in tare.source
    a, b = tare.apply(th_in[:3], th_out[:3])
    assert b[0] == 0.0
    assert np.mean(a / RATIO - b) == pytest.approx(0.0, abs=1e-15)
    running = no_load_tare(th_in[:3], th_out[:3], tq[:3], RATIO, 412.0, t[:3])
    assert running.tared and not running.complete  # more no-load samples may follow
    short = no_load_tare(th_in[:3], th_out[:3], tq[:3], RATIO, 412.0, t[:3], max_s=0.15)
    assert short.complete and "2 samples" in short.source
    loaded = no_load_tare(th_in, th_out, np.full(5, 400.0), RATIO, 412.0, t)
    assert not loaded.tared and "opens loaded" in loaded.source


def test_a_run_opening_on_a_load_ramp_is_tared_at_zero_torque_not_at_its_mean():
    """The load ramps from zero at the first sample (te_accuracy does), so the no-load run holds torques up to 2 %
    of rated: their mean twist is the elastic twist of ~1 % rated, which a mean tare would take for zero (seed002_rv's
    dynamic stiffness at 10 % rated read 7 % high). The tare is the twist at zero torque, and the stiffness exact."""
    rng = np.random.default_rng(7)
    fs = 10000.0
    t = np.arange(5000) / fs
    th_in = 2 * np.pi * 400 / 60 * t + 1.3
    tq = 41.2 * np.clip(t / 0.2, 0.0, 1.0)
    th_out = th_in / RATIO - tq / K_TRUE * RAD_PER_ARCMIN - 0.4
    tare = no_load_tare(th_in, th_out, tq + rng.normal(0.0, 0.05, t.size), RATIO, 412.0, t)
    assert tare.tared and "no-load run" in tare.source
    a, b = tare.apply(th_in, th_out)
    # the twist at zero torque, arcmin (a mean tare leaves -0.036)
    assert (a[0] / RATIO - b[0]) / RAD_PER_ARCMIN == pytest.approx(0.0, abs=5e-4)
    run = {"encoders": _blocks("encoders", ("input_angle_rad", "output_angle_rad"), np.column_stack([th_in, th_out]),
                               fs),
           "torque": _blocks("torque", ("input_torque_nm", "output_torque_nm"), np.column_stack([tq / RATIO, tq]), fs)}
    assert analyze(run, INFO).stiffness.mean_nm_per_arcmin == pytest.approx(K_TRUE, rel=1e-3)


def test_analyze_unwraps_and_tares_arbitrary_encoder_zeros():
    run = _loaded_run()
    rep = analyze(run, INFO, t_range=(0.5, 1.0))
    assert rep.angle_tare.tared and "no-load" in rep.angle_tare.source
    assert rep.stiffness.mean_nm_per_arcmin == pytest.approx(K_TRUE, rel=1e-3)
    assert rep.te.peak_to_peak_arcsec == pytest.approx(1.0, rel=0.02)
    assert rep.input_speed_rpm == pytest.approx(1215.0, rel=1e-6)
    # the same figures as from multi-turn encoders read from zero
    ref = analyze(_loaded_run(zero_in=0.0, zero_out=0.0, single_turn=False), INFO, t_range=(0.5, 1.0))
    assert rep.stiffness.mean_nm_per_arcmin == pytest.approx(ref.stiffness.mean_nm_per_arcmin, rel=1e-6)
    assert rep.te.peak_to_peak_arcsec == pytest.approx(ref.te.peak_to_peak_arcsec, rel=1e-6)
    # without the tare, the encoders' zeros swamp the twist
    raw = analyze(run, INFO, t_range=(0.5, 1.0), tare=AngleTare())
    assert abs(raw.stiffness.mean_nm_per_arcmin - K_TRUE) > 0.5 * K_TRUE
    assert rep.to_dict()["angle_tare"]["tared"] is True


def test_a_run_without_no_load_samples_is_reported_untared():
    run = _loaded_run()
    loaded = {k: [b for b in v if b.t0_s >= 0.5] for k, v in run.items()}
    rep = analyze(loaded, INFO)
    assert not rep.angle_tare.tared and "not tared" in rep.angle_tare.source
    enc_only = analyze({"encoders": run["encoders"]}, INFO)
    assert not enc_only.angle_tare.tared and "no torque stream" in enc_only.angle_tare.source


def test_streaming_tare_is_the_batch_tare_whenever_results_are_asked():
    run = _loaded_run()
    blocks = sorted(run["encoders"] + run["torque"], key=lambda b: (b.t0_s, b.stream))
    finals = []
    for ask_every in (3, 7):
        live = StreamingFigures(INFO, window_s=0.3)
        for i, b in enumerate(blocks):
            live.update(b)
            if i % ask_every == 0:
                live.result()
        res = live.result()  # a loaded-only window
        assert live.tare is not None and live.tare.tared and live.tare.complete
        finals.append(live.tare)
        batch = analyze(run, INFO, t_range=live.window())
        assert batch.angle_tare == live.tare
        assert res.stiffness.mean_nm_per_arcmin == pytest.approx(batch.stiffness.mean_nm_per_arcmin, rel=1e-9)
        assert res.stiffness.mean_nm_per_arcmin == pytest.approx(K_TRUE, rel=1e-3)
    assert finals[0] == finals[1]
    live.reset_tare()
    assert not live.result().angle_tare.tared and live.tare is None  # no blocks since the reset


def test_block_by_block_unwrap_equals_the_whole_stream_across_a_lost_block():
    from rv_analysis.signals import AngleUnwrapper

    fs = 10000.0
    t = np.arange(20000) / fs
    theta = TWO_PI * 20.25 * t
    keep = np.ones(len(t), bool)
    keep[7000:7500] = False  # a lost block: 50 ms, 1.01 turns
    t_k, wrapped = t[keep], np.mod(theta, TWO_PI)[keep]
    whole = unwrap_angle(wrapped, t_k)
    unwrapper = AngleUnwrapper()
    parts = [unwrapper.feed(t_k[k:k + 500], wrapped[k:k + 500]) for k in range(0, len(t_k), 500)]
    assert np.max(np.abs(np.concatenate(parts) - whole)) < 1e-9
    assert np.max(np.abs(whole - theta[keep])) < 1e-9


def test_stiffness_survives_a_lost_encoder_block_on_a_single_turn_encoder():
    run = _loaded_run()
    run["encoders"] = [b for b in run["encoders"] if not 0.6 <= b.t0_s < 0.65]
    rep = analyze(run, INFO, t_range=(0.5, 1.0))
    assert rep.streams["encoders"].missing == 500
    assert rep.stiffness.mean_nm_per_arcmin == pytest.approx(K_TRUE, rel=1e-3)
