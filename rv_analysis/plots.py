"""PNG plots of analysis reports (matplotlib, Agg backend): spectra, hysteresis loops and the case temperature, of one
run (`rv-rig analyze --plots`) or overlaid for several (`rv-rig compare`)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from rv_analysis.figures import AnalysisReport

KINDS = ("te_spectrum", "te_orders", "vibration_psd", "hysteresis", "lost_motion", "case_temperature")
LINEAR = ("hysteresis", "lost_motion", "case_temperature")  # the kinds on linear axes (the spectra: log y)


def _series(rep: AnalysisReport, kind: str) -> tuple[np.ndarray, np.ndarray, list[tuple[float, float, str]]] | None:
    """(x, y, peaks) of a report for a plot kind, or None when the report has no such data."""
    te, vib, hy = rep.te, rep.vibration, rep.hysteresis
    if kind == "te_spectrum" and te is not None and len(te.freq_hz):
        return te.freq_hz[1:], te.spectrum_arcsec[1:], [(p.frequency, p.amplitude, p.label or f"{p.frequency:.1f} Hz")
                                                          for p in te.peaks]
    if kind == "te_orders" and te is not None and len(te.orders):
        return te.orders[1:], te.order_spectrum_arcsec[1:], []
    if kind == "vibration_psd" and vib is not None and len(vib.freq_hz):
        return vib.freq_hz[1:], vib.psd_m2_s4_per_hz[1:], [(p.frequency, p.amplitude ** 2,
                                                            p.label or f"{p.frequency:.0f} Hz") for p in vib.peaks]
    if kind == "hysteresis" and hy is not None and len(hy.loop_torque_nm):
        return hy.loop_twist_arcmin, hy.loop_torque_nm, []
    lm = rep.lost_motion
    if kind == "lost_motion" and lm is not None and len(lm.loop_torque_nm):
        return lm.loop_twist_arcmin, lm.loop_torque_nm, []
    th = rep.thermal
    if kind == "case_temperature" and th is not None and len(th.time_s) > 1:
        return (th.time_s - th.time_s[0]) / 60.0, th.temperature_c, []
    return None


def available(rep: AnalysisReport, kind: str) -> bool:
    return _series(rep, kind) is not None


def _title(kind: str, runs: list[tuple[str, AnalysisReport]], title: str) -> str:
    if len(runs) > 1:
        return {"te_spectrum": "TE spectra", "te_orders": "TE order spectra", "vibration_psd":
                "housing vibration spectra", "hysteresis": "hysteresis loops",
                "lost_motion": "lost-motion cycles", "case_temperature": "case temperatures"}[kind]
    rep = runs[0][1]
    if kind == "te_spectrum":
        return f"{title} transmission error spectrum"
    if kind == "te_orders":
        return f"{title} TE order spectrum"
    if kind == "vibration_psd":
        return f"{title} housing acceleration (RMS {rep.vibration.rms_g:.3g} g, ISO zone {rep.vibration.iso_zone})"
    if kind == "case_temperature":
        th = rep.thermal
        fit = (f": fit {th.steady_temperature_c:.2f} C steady, tau {th.time_constant_s:.0f} s" if len(th.fitted_c)
               else f", {th.rise_rate_k_per_min:.3g} K/min")
        return f"{title} case temperature{fit}"
    if kind == "lost_motion":
        lm = rep.lost_motion
        return (f"{title} lost motion at {len(lm.positions)} position(s): max {lm.lost_motion_max_arcmin:.3f}', "
                f"mean {lm.lost_motion_mean_arcmin:.3f}'")
    h = rep.hysteresis
    return f"{title} hysteresis: {h.rigidity_nm_per_arcmin:.1f} N.m/arcmin, LM {h.lost_motion_arcmin:.3f}'"


LABELS = {"te_spectrum": ("frequency (Hz)", "TE amplitude (arcsec)"),
          "te_orders": ("order of the output revolution", "TE amplitude (arcsec)"),
          "vibration_psd": ("frequency (Hz)", "PSD ((m/s^2)^2/Hz)"),
          "hysteresis": ("twist (arcmin)", "output torque (N.m)"),
          "lost_motion": ("twist (arcmin)", "output torque (N.m)"),
          "case_temperature": ("time from the window's start (min)", "case temperature (C)")}


def plot_reports(runs: list[tuple[str, AnalysisReport]], out_dir: str | Path, kinds: tuple[str, ...] = KINDS,
                 title: str = "", dpi: int = 110) -> list[Path]:
    """One PNG per kind that a run has data for (overlaid, with a legend, for several runs; peak labels for one)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    written: list[Path] = []
    for kind in kinds:
        have = [(label, rep, _series(rep, kind)) for label, rep in runs if _series(rep, kind) is not None]
        if not have:
            continue
        loops = kind in ("hysteresis", "lost_motion")
        keyed = len(runs) == 1 and bool(have[0][2][2])  # one run's labelled peaks: numbered, with a key beside
        fig, ax = plt.subplots(figsize=(6, 5) if loops else (12, 4.5) if keyed else (9, 4))
        for label, _rep, (x, y, peaks) in have:
            (ax.plot if kind in LINEAR else ax.semilogy)(
                x, y, lw=0.8, label=label or ("thermometer readings" if kind == "case_temperature" else None))
        if kind == "case_temperature" and len(runs) == 1 and len(runs[0][1].thermal.fitted_c):
            ax.plot(have[0][2][0], runs[0][1].thermal.fitted_c, "--", color="C3", lw=1.0, label="fitted warming law")
            ax.legend()
        ax.set(xlabel=LABELS[kind][0], ylabel=LABELS[kind][1], title=_title(kind, runs, title))
        ax.grid(True, which="both", alpha=0.3)
        if len(runs) > 1:
            ax.legend()
        if keyed:
            peaks = sorted(have[0][2][2])
            for i, (px, py, _text) in enumerate(peaks, start=1):
                ax.plot(px, py, "v", color="C3", ms=4)
                ax.annotate(str(i), (px, py), xytext=(0, 4), textcoords="offset points", ha="center", fontsize=7)
            unit = "order" if kind == "te_orders" else "Hz"
            fig.text(0.70, 0.88, "\n".join([f"{'':>2}  {unit:>8}  line"] + [
                f"{i:>2}  {px:8.1f}  {_peak_name(text)}" for i, (px, _py, text) in enumerate(peaks, start=1)]),
                     va="top", family="monospace", fontsize=7)
            fig.tight_layout(rect=(0.0, 0.0, 0.68, 1.0))
        else:
            fig.tight_layout()
        path = out / f"{kind}.png"
        fig.savefig(path, dpi=dpi)
        plt.close(fig)
        written.append(path)
    return written


def _peak_name(label: str) -> str:
    """A peak's label for the key: 'first_stage_mesh_hz - 1x crank_rotation' as 'first stage mesh - 1x crank
    rotation' (the frequency is in its own column)."""
    return label.replace("_hz", "").replace("_", " ") if not label.endswith(" Hz") else ""


def write_plots(rep: AnalysisReport, out_dir: str | Path, title: str = "") -> list[Path]:
    """te_spectrum.png, te_orders.png, vibration_psd.png, hysteresis.png, lost_motion.png, case_temperature.png for
    what one report holds."""
    return plot_reports([("", rep)], out_dir, KINDS, title)
