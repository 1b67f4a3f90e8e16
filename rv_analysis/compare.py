"""Compare two runs (e.g. a simulated run and real rig data): the same analysis on both, a metrics table (A, B,
difference, relative difference), overlay plots, and what could not be compared (a channel one side lacks)."""

from __future__ import annotations

import math
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from rv_analysis.figures import ENC, IN_ANGLE, OUT_ANGLE, AnalysisReport
from rv_analysis.plots import available, plot_reports
from rv_analysis.signals import in_window, unwrap_angle
from rv_analysis.te import TEResult
from rv_msgs_py.blocks import SampleBlock
from rv_msgs_py.definitions import transmission_error_rad
from rv_msgs_py.units import RAD_PER_ARCSEC

if TYPE_CHECKING:  # matplotlib is imported where the plots are drawn
    from matplotlib.figure import Figure

METRICS = [("stiffness", "mean_nm_per_arcmin", "dynamic stiffness mean", "N.m/arcmin"),
           ("stiffness", "peak_to_peak_nm_per_arcmin", "dynamic stiffness p-p", "N.m/arcmin"),
           ("stiffness", "mean_twist_arcmin", "mean twist", "arcmin"),
           ("hysteresis", "rigidity_nm_per_arcmin", "torsional rigidity", "N.m/arcmin"),
           ("hysteresis", "lost_motion_arcmin", "lost motion", "arcmin"),
           ("hysteresis", "hysteresis_loss_arcmin", "hysteresis loss", "arcmin"),
           ("lost_motion", "lost_motion_max_arcmin", "lost motion, max", "arcmin"),
           ("lost_motion", "lost_motion_mean_arcmin", "lost motion, mean", "arcmin"),
           ("te", "peak_to_peak_arcsec", "TE peak-to-peak", "arcsec"), ("te", "rms_arcsec", "TE RMS", "arcsec"),
           ("vibration", "rms_g", "acceleration RMS", "g"), ("vibration", "velocity_rms_mm_s", "velocity RMS", "mm/s"),
           ("efficiency", "efficiency", "efficiency", ""),
           ("efficiency", "no_load_running_torque_nm", "no-load running torque", "N.m"),
           ("thermal", "case_temperature_mean_c", "case temperature", "C"),
           ("thermal", "rise_rate_k_per_min", "case temperature rise rate", "K/min")]
# metrics on an interval scale (degrees Celsius): their difference is a figure, their ratio is not
NO_RELATIVE = {"case_temperature_mean_c"}
# A relative difference beyond this (+-1000 %) says only that A is near zero against B (a signed figure: a mean twist
# of -1.5e-5 arcmin against 1.75, a rise rate of -2e-12 K/min against 0.3 gave 11774930 % and 1.3e13 %): it is left
# out, the two figures and their difference stand.
MAX_RELATIVE = 10.0


def relative_difference(a: float, b: float) -> float:
    """(b - a) / |a|, NaN where a is zero or not finite or the ratio exceeds MAX_RELATIVE."""
    if not (math.isfinite(a) and math.isfinite(b)) or a == 0.0:
        return math.nan
    rel = (b - a) / abs(a)
    return rel if abs(rel) <= MAX_RELATIVE else math.nan


def figure_text(value: float, spec: str) -> str:
    """A metric as text, "-" where a side has none (an invalid figure is NaN)."""
    return format(value, spec) if math.isfinite(value) else "-"


def metrics_table(a: AnalysisReport, b: AnalysisReport) -> tuple[list[dict], list[str]]:
    rows, missing = [], []
    for fam, key, label, unit in METRICS:
        ra, rb = getattr(a, fam), getattr(b, fam)
        if ra is None or rb is None:
            side = "A" if ra is None else "B"
            if ra is not None or rb is not None:
                missing.append(f"{label}: {side} has no {fam} data")
            continue
        va, vb = float(getattr(ra, key)), float(getattr(rb, key))
        diff = vb - va
        rows.append({"metric": label, "unit": unit, "A": va, "B": vb, "difference": diff,
                     "relative": relative_difference(va, vb) if key not in NO_RELATIVE else math.nan,
                     "valid": bool(ra.valid and rb.valid)})
    return rows, missing


def _te_over_one_rev(streams: dict[str, SampleBlock], te: TEResult | None
                     ) -> tuple[np.ndarray, np.ndarray] | None:
    """The unwrapped input and output angles (rad) over the stretch the run's TE figure was taken on (the
    steady-load tail: before it a load ramp's elastic twist, 100 arcsec on seed002_run, would swamp the TE), all of
    the run when it has no TE figure; None without encoder data."""
    if ENC not in streams:
        return None
    s = streams[ENC]
    t = s.times_s()
    th_in, th_out = unwrap_angle(s.channel(IN_ANGLE), t), unwrap_angle(s.channel(OUT_ANGLE), t)
    if te is not None and math.isfinite(te.t_start_s) and math.isfinite(te.t_end_s):
        sel = in_window(t, te.t_start_s, te.t_end_s, s.period_s)
        if np.sum(sel) > 1:
            th_in, th_out = th_in[sel], th_out[sel]
    return th_in, th_out


def write_report(a: AnalysisReport, b: AnalysisReport, streams_a: dict[str, SampleBlock],
                 streams_b: dict[str, SampleBlock], ratio: float, out_dir: str | Path,
                 labels: tuple[str, str] = ("A", "B"), fmt: str = "md") -> tuple[Path, list[dict], list[str]]:
    """report.md (or .html) with the metrics table and PNG overlays in out_dir: (report path, metrics rows, what
    could not be compared)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    rows, missing = metrics_table(a, b)
    plots = []

    def save(fig: Figure, name: str) -> None:
        fig.tight_layout()
        fig.savefig(out / name, dpi=100)
        plt.close(fig)
        plots.append(name)

    # TE over one output revolution (by output angle)
    te_ab = [_te_over_one_rev(s, r.te) for s, r in ((streams_a, a), (streams_b, b))]
    if all(x is not None for x in te_ab):
        fig, ax = plt.subplots(figsize=(9, 4))
        for (th_in, th_out), lab in zip(te_ab, labels):
            phi = np.degrees(np.mod(th_out - th_out[0], 2 * np.pi))
            one = np.abs(th_out - th_out[0]) <= 2 * np.pi
            te = transmission_error_rad(th_in, th_out, ratio) / RAD_PER_ARCSEC
            ax.plot(phi[one], te[one] - np.mean(te[one]), ".", ms=1, label=lab)
        ax.set(xlabel="output angle from the stretch's start (deg)", ylabel="TE - mean (arcsec)",
               title="TE over (at most) one output revolution of each run's TE stretch (its steady-load tail)")
        ax.legend()
        save(fig, "te_one_revolution.png")
    else:
        missing.append("TE over one revolution: " + " and ".join(l for l, x in zip(labels, te_ab) if x is None)
                       + " has no encoder data")
    both = [k for k in ("te_orders", "hysteresis", "lost_motion", "vibration_psd", "case_temperature")
            if available(a, k) and available(b, k)]
    if a.te is not None and b.te is not None and "te_orders" not in both:
        missing.append("TE order spectra: the output turns less than a quarter revolution in one of the runs")
    plots += [p.name for p in plot_reports([(labels[0], a), (labels[1], b)], out, both, dpi=100)]
    lines = [f"# Comparison: {labels[0]} (A) vs {labels[1]} (B)", "",
             "| metric | unit | A | B | B - A | relative | both valid |", "|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['metric']} | {r['unit']} | {figure_text(r['A'], '.5g')} | {figure_text(r['B'], '.5g')} | "
                     f"{figure_text(r['difference'], '.4g')} | {figure_text(r['relative'], '.2%')} | "
                     f"{'yes' if r['valid'] else 'no'} |")
    lines += ["", "## Could not compare", ""] + ([f"- {m}" for m in missing] or ["- (nothing)"])
    lines += ["", "## Plots", ""] + [f"![{p}]({p})" for p in plots]
    text = "\n".join(lines) + "\n"
    if fmt == "html":
        import html

        body = "".join(f"<p>{html.escape(l)}</p>" if not l.startswith("![") else
                       f'<img src="{l[l.index("(") + 1:-1]}">' for l in lines)
        path = out / "report.html"
        path.write_text(f"<html><body>{body}</body></html>")
    else:
        path = out / "report.md"
        path.write_text(text)
    return path, rows, missing
