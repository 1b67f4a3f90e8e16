"""hold_until_settled: the program step that holds every setpoint until the case temperature settles (a
temperature-rise test's end), judged on the case thermometer's readings by their least-squares slope over the
window. Its parameters' errors, and a window too short for the thermometer's rate; the trailing slope against a
fit of the window's readings; a warming case that settles where the criterion first holds, the steps after it moved
forward and the run ending with the program; the same case on a coarse, noisy thermometer; a held case settling
after one window; a case that does not settle within the step's longest duration; the live table's step names after
such a step; the CLI's report."""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest
import yaml

from rv_sim_node.params import ParameterError, load_reducer
from rv_sim_node.rig.config import RigConfig, SensorsConfig, ThermometerConfig
from rv_sim_node.rig.program import parse_program, segments, step_at
from rv_sim_node.rig.rig import Rig, describe_settling
from rv_sim_node.rig.settling import TrailingSlope

RATE_K_PER_H, WINDOW_S = 360.0, 1.0  # 0.1 K/s: the 5 J/K case below settles ~12 s after its load comes on


def _program(settle: dict, after: list[dict] | None = None) -> dict:
    return {"name": "settle_test", "steps": [
        {"ramp_speed": {"to_rpm": 1215, "over_s": 0.1}}, {"ramp_load": {"to_percent_rated": 100, "over_s": 0.1}},
        {"hold_until_settled": settle}, *(after or [])]}


def _warming_rv40e(capacity_j_k: float | None = 5.0):
    """rv40e_class (24.4 W of friction heat at 1215 rpm and rated load) with a small case: R C = 3 s, 14.6 K rise;
    None: its case held."""
    red = load_reducer("rv40e_class")
    return dataclasses.replace(red, housing=dataclasses.replace(
        red.housing, thermal_capacity_j_per_k=capacity_j_k, thermal_resistance_k_w=0.6 if capacity_j_k else None))


def _thermometer(noise_k: float = 0.0, resolution_k: float = 0.0, rate_hz: float = 10.0) -> RigConfig:
    """A rig whose case thermometer has this noise and resolution; by default none, at the heat balance's update
    rate: its readings are the case's."""
    return RigConfig(sensors=SensorsConfig(case_thermometer=ThermometerConfig(
        rate_hz=rate_hz, noise_rms_kelvin=noise_k, resolution_kelvin=resolution_k)))


def _fitted_slope_k_per_h(run, t_end_s: float, window_s: float) -> tuple[float, int]:
    """The slope of a line fitted (numpy's polyfit) to the run's thermometer readings in [t_end - window, t_end]."""
    temp = run.streams["temperature"]
    t, y = temp.times_s(), temp.data[:, 0]
    sel = (t >= t_end_s - window_s - 1e-9) & (t <= t_end_s + 1e-9)
    return float(np.polyfit(t[sel], y[sel], 1)[0]) * 3600.0, int(sel.sum())


def _law_slope_k_per_s(t_s: float, rise_k: float, tau_s: float, window_s: float) -> float:
    """The least-squares slope over [t - window, t] of a case warming by rise_k (1 - e^(-t / tau))."""
    s = np.linspace(t_s - window_s, t_s, 2001)
    return float(np.polyfit(s, rise_k * (1.0 - np.exp(-s / tau_s)), 1)[0])


def test_the_trailing_slope_is_the_fit_of_the_window_s_readings_as_it_moves_over_hours():
    rng = np.random.default_rng(7)
    t = 3.0e4 + np.arange(0.0, 7200.0, 0.5)  # 2 h of 2 Hz readings, eight hours into a run
    y = 310.0 + 5.0 * np.exp(-(t - t[0]) / 1800.0) + rng.normal(0.0, 0.01, t.size)
    trail = TrailingSlope(600.0)
    assert math.isnan(trail.slope(t[0])[0])  # nothing yet
    trail.add(t[:1], y[:1])
    assert trail.slope(t[0]) == (pytest.approx(math.nan, nan_ok=True), 1)
    checked, k = 0, 1
    for n in rng.integers(1, 40, size=1000):  # blocks of 1-39 readings, as periods bring them
        if k >= t.size:
            break
        trail.add(t[k:k + n], y[k:k + n])
        k = min(k + n, t.size)
        now = t[k - 1] + 0.2
        slope, count = trail.slope(now)
        sel = (t[:k] >= now - 600.0)
        assert count == sel.sum()
        assert slope == pytest.approx(np.polyfit(t[:k][sel], y[:k][sel], 1)[0], rel=1e-7, abs=1e-12)
        checked += 1
    assert checked > 300 and k == t.size
    assert len(trail._ty) <= 4 * 1201  # the readings before the window are dropped, not kept for the whole run


def test_a_settling_window_too_short_for_the_thermometer_s_rate_is_refused_by_field():
    prog = parse_program(_program({"rate_k_per_h": 1.0, "window_s": 0.3, "max_s": 10.0}), "x")
    with pytest.raises(ParameterError) as exc:
        Rig(_warming_rv40e(None), prog)  # the default thermometer reads at 10 Hz: 3 readings in 0.3 s
    assert ("steps[2] (hold_until_settled).window_s = 0.3: must hold at least 5 readings of the case thermometer "
            "(at 10 Hz): at least 0.5 s") in str(exc.value), str(exc.value)
    Rig(_warming_rv40e(None), prog, config=_thermometer(rate_hz=20.0))  # 6 readings: accepted


@pytest.mark.parametrize("settle, fragment", [
    ({"rate_k_per_h": 1, "window_s": 600}, "steps[2] (hold_until_settled).max_s = None: required parameter is missing"),
    ({"rate_k_per_h": 0, "window_s": 600, "max_s": 3600}, "rate_k_per_h = 0.0: must be positive"),
    ({"rate_k_per_h": 1, "window_s": -5, "max_s": 3600}, "window_s = -5.0: must be positive"),
    ({"rate_k_per_h": 1, "window_s": 600, "max_s": 300}, "max_s = 300.0: must be at least window_s (600 s)"),
    ({"rate_k_per_h": 1, "window_s": 600, "max_s": 3600, "duration_s": 5}, "unknown parameter"),
])
def test_bad_settling_parameters_name_the_step_and_field(settle, fragment):
    with pytest.raises(ParameterError) as exc:
        parse_program(_program(settle), "x.yaml")
    assert fragment in str(exc.value), str(exc.value)


def test_a_warming_case_settles_where_the_criterion_first_holds_and_the_program_moves_on():
    settle = {"rate_k_per_h": RATE_K_PER_H, "window_s": WINDOW_S, "max_s": 60.0}
    rig = Rig(_warming_rv40e(), parse_program(_program(settle, [{"hold": {"duration_s": 0.5}}]), "x"),
              config=_thermometer())
    assert rig.program_duration_s() == pytest.approx(60.7)  # planned: the step's longest
    run = rig.collect()
    (entry,) = run.stats["settling"]
    assert entry["settled"] and entry["step"].startswith("hold_until_settled(")
    # the law's estimate: the slope of a 14.6 K rise with tau = 3 s over the window falls to 0.1 K/s 12.2 s after
    # the load (12.4 s into the run; the heat varies a little with the speed's ripple and the mesh)
    law_s = next(t for t in np.arange(1.0, 30.0, 0.01) if _law_slope_k_per_s(t, 14.6, 3.0, WINDOW_S) <= 0.1)
    assert law_s == pytest.approx(12.2, abs=0.05)
    assert 10.0 < entry["after_s"] < 15.0 and abs(entry["after_s"] - law_s) < 0.5, entry
    end_s = entry["t_s"]
    assert [t for t, _ in run.step_log][-1] == pytest.approx(end_s)  # the hold after it begins there
    assert rig.t == pytest.approx(end_s + 0.5) and rig.program_end_s() == pytest.approx(rig.t)
    assert run.streams["encoders"].t_last_s == pytest.approx(end_s + 0.5, abs=2e-3)
    # the criterion, from the thermometer's readings: met at the step's end (the period of its reading), not at the
    # reading before
    rate, count = _fitted_slope_k_per_h(run, end_s, WINDOW_S)
    assert entry["rate_k_per_h"] == pytest.approx(rate, rel=1e-9) and entry["readings"] == count == 11
    assert abs(rate) <= RATE_K_PER_H and _fitted_slope_k_per_h(run, end_s - 0.1, WINDOW_S)[0] > RATE_K_PER_H
    temp = run.streams["temperature"]
    assert entry["case_temperature_k"] == pytest.approx(np.interp(end_s, temp.times_s(), temp.data[:, 0]), abs=1e-3)
    text = describe_settling(entry)
    assert text.startswith("hold_until_settled(") and " settled after " in text
    assert "its thermometer's readings changing" in text and "K/h over the last 1 s (11 readings" in text


def test_a_coarse_noisy_thermometer_s_readings_are_what_the_step_judges():
    """0.05 K of noise and a 0.1 K resolution: the slope over 2 s of 10 Hz readings scatters by ~0.04 K/s about
    the case's, so the step ends near where the exact thermometer's does, on the fit of the readings it had."""
    settle = {"rate_k_per_h": RATE_K_PER_H, "window_s": 2.0, "max_s": 60.0}
    ends = []
    for cfg in (_thermometer(), _thermometer(noise_k=0.05, resolution_k=0.1)):
        run = Rig(_warming_rv40e(), parse_program(_program(settle), "x"), config=cfg).collect()
        (entry,) = run.stats["settling"]
        assert entry["settled"]
        rate, count = _fitted_slope_k_per_h(run, entry["t_s"], 2.0)
        assert entry["rate_k_per_h"] == pytest.approx(rate, rel=1e-9) and entry["readings"] == count == 21
        assert abs(rate) <= RATE_K_PER_H
        ends.append(entry["after_s"])
    coarse = run.streams["temperature"].data[:, 0]
    assert np.allclose(np.round(coarse / 0.1) * 0.1, coarse)  # the readings judged were the rounded ones
    assert ends[0] != ends[1] and abs(ends[1] - ends[0]) < 1.5, ends


def test_the_settling_status_tells_how_the_judgement_stands_while_the_step_runs():
    settle = {"rate_k_per_h": RATE_K_PER_H, "window_s": WINDOW_S, "max_s": 60.0}
    rig = Rig(_warming_rv40e(), parse_program(_program(settle), "x"), config=_thermometer())
    statuses = []
    while not rig.program_done:
        before = rig.settling_status()
        rig.advance(0.1)
        statuses.append((rig.t, before, rig.settling_status()))
    assert statuses[0][1] is None and statuses[-1][2] is None  # none before the step, none once it ended
    during = [(t, st) for t, st, _ in statuses[1:] if st is not None]
    first = [st for t, st in during if st["after_s"] < WINDOW_S - 1e-9]
    assert first and all(math.isnan(st["rate_k_per_h"]) and st["readings"] == 0 for st in first)
    judged = [st["rate_k_per_h"] for t, st in during if st["readings"]]
    assert len(judged) > 50 and all(r > RATE_K_PER_H for r in judged) and judged == sorted(judged, reverse=True)
    assert {(st["limit_k_per_h"], st["window_s"]) for t, st in during} == {(RATE_K_PER_H, WINDOW_S)}
    (entry,) = rig.settle_log
    assert entry["rate_k_per_h"] <= RATE_K_PER_H < judged[-1]


def test_a_held_case_settles_one_window_after_the_step_begins():
    settle = {"rate_k_per_h": 1.0, "window_s": 0.5, "max_s": 10.0}
    rig = Rig(_warming_rv40e(None), parse_program(_program(settle), "x"), config=_thermometer())
    run = rig.collect()
    (entry,) = run.stats["settling"]
    assert entry["settled"] and entry["after_s"] == pytest.approx(0.5, abs=0.011)  # to the collect's 10 ms block
    assert entry["rate_k_per_h"] == 0.0 and rig.t == pytest.approx(0.7, abs=0.011)


@pytest.mark.parametrize("max_s, block_s", [(2.0, 0.01), (1.0, 0.01), (1.0, 0.37)])
def test_a_case_that_does_not_settle_holds_for_the_step_s_longest_duration_and_says_so(max_s, block_s):
    """Judged on its readings up to its longest duration's end, also where that is its first window's end and where
    it falls inside a block."""
    settle = {"rate_k_per_h": 0.01, "window_s": 1.0, "max_s": max_s}  # 0.01 K/h while the case rises ~2 K/s
    rig = Rig(_warming_rv40e(), parse_program(_program(settle, [{"hold": {"duration_s": 0.2}}]), "x"))
    run = rig.collect(block_s=block_s)
    (entry,) = run.stats["settling"]
    assert not entry["settled"] and entry["after_s"] == pytest.approx(max_s)
    assert entry["rate_k_per_h"] > 1000.0 and entry["readings"] == 11 and rig.t == pytest.approx(max_s + 0.4)
    rate, _ = _fitted_slope_k_per_h(run, entry["t_s"], 1.0)
    assert entry["rate_k_per_h"] == pytest.approx(rate, rel=1e-9)
    assert [t for t, _ in run.step_log][-1] == pytest.approx(entry["t_s"])  # the hold after it, at its end
    enc, temp = run.streams["encoders"], run.streams["temperature"]  # every sample, across an advance's rounds
    assert enc.n == round(rig.t * enc.rate_hz) + 1 and temp.n == round(rig.t * temp.rate_hz) + 1
    assert f"did not settle after {max_s:.1f} s" in describe_settling(entry)


def test_the_live_table_names_the_steps_after_one_that_ended_early_from_their_reported_starts():
    prog = parse_program(_program({"rate_k_per_h": 1.0, "window_s": 60.0, "max_s": 600.0},
                                  [{"hold": {"duration_s": 2.0}}, {"free_load": {}}, {"hold": {"duration_s": 1.0}}]),
                         "x")
    segs = segments(prog, 412.0, 81.0)
    # planned: the settling hold from 0.2 s to 600.2 s
    assert step_at(segs, 100.0).kind == "hold_until_settled" and step_at(segs, 601.0).kind == "hold"
    # the sim reports that the hold after it began at 75.2 s: the steps from there take their durations from it
    starts = {0: 0.0, 1: 0.1, 2: 0.2, 3: 75.2}
    assert step_at(segs, 75.0, starts=starts).kind == "hold_until_settled"
    assert step_at(segs, 76.0, starts=starts).kind == "hold"
    assert step_at(segs, 77.5, starts=starts).kind == "hold"  # the last hold (free_load takes no time)
    assert step_at(segs, 78.3, starts=starts) is None
    # a start not yet reported, or an index the program does not have, changes nothing
    assert step_at(segs, 100.0, starts={0: 0.0, 9: 1.0}).kind == "hold_until_settled"


def test_simulate_reports_each_settling_step(tmp_path, capsys):
    from rv_rig.cli import main

    prog_file = tmp_path / "settle.yaml"
    prog_file.write_text(yaml.safe_dump(_program({"rate_k_per_h": RATE_K_PER_H, "window_s": WINDOW_S,
                                                  "max_s": 60.0})), encoding="utf-8")
    out = tmp_path / "run.npz"
    assert main(["simulate", "rv40e_class", "--program", str(prog_file), "--set",
                 "housing.thermal_capacity_j_per_k=5", "--out", str(out), "--quiet", "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    (entry,) = summary["settling"]
    assert entry["settled"] and 10.0 < entry["after_s"] < 15.0
    assert summary["sim_s"] == pytest.approx(entry["t_s"]) and math.isfinite(entry["rate_k_per_h"])


def test_the_live_table_shows_a_settling_step_s_judgement_from_the_sim_s_diagnostics():
    from rv_rig.run import _step_text

    step = parse_program(_program({"rate_k_per_h": 2.0, "window_s": 600.0, "max_s": 3600.0}), "x").steps[2]
    sim = {"settling_rate_k_per_h": "3.214", "settling_readings": "6001", "settling_limit_k_per_h": "2",
           "settling_window_s": "600"}
    assert _step_text(step, sim) == "settling 3.21 / 2 K/h"
    assert _step_text(step, sim | {"settling_rate_k_per_h": "nan"}) == "settling: first 600 s window"
    assert _step_text(step, sim | {"settling_rate_k_per_h": "10215.7"}) == "settling 10216 / 2 K/h"
    assert _step_text(step, {}) == step.describe()  # a sim that does not say (or not yet)
    hold = parse_program(_program({"rate_k_per_h": 2.0, "window_s": 600.0, "max_s": 3600.0}), "x").steps[0]
    assert _step_text(hold, sim) == hold.describe() and _step_text(None, sim) == ""
