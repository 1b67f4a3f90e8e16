"""PNG plots of an analysis report (matplotlib, Agg backend): spectra and the hysteresis loop."""

from __future__ import annotations

from pathlib import Path

from rv_analysis.figures import AnalysisReport


def write_plots(rep: AnalysisReport, out_dir: str | Path, title: str = "") -> list[Path]:
    """Write te_spectrum.png, te_orders.png, vibration_psd.png, hysteresis.png for what the report holds."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    written: list[Path] = []

    def save(fig, name):
        path = out / name
        fig.tight_layout()
        fig.savefig(path, dpi=110)
        plt.close(fig)
        written.append(path)

    te = rep.te
    if te is not None and len(te.freq_hz):
        fig, ax = plt.subplots(figsize=(9, 4))
        ax.semilogy(te.freq_hz[1:], te.spectrum_arcsec[1:], lw=0.8)
        for p in te.peaks:
            ax.annotate(p.label or f"{p.frequency:.1f} Hz", (p.frequency, p.amplitude), fontsize=7, rotation=60)
        ax.set(xlabel="frequency (Hz)", ylabel="TE amplitude (arcsec)", title=f"{title} transmission error spectrum")
        ax.grid(True, which="both", alpha=0.3)
        save(fig, "te_spectrum.png")
    if te is not None and len(te.orders):
        fig, ax = plt.subplots(figsize=(9, 4))
        ax.semilogy(te.orders[1:], te.order_spectrum_arcsec[1:], lw=0.8)
        ax.set(xlabel="order of the output revolution", ylabel="TE amplitude (arcsec)",
               title=f"{title} TE order spectrum")
        ax.grid(True, which="both", alpha=0.3)
        save(fig, "te_orders.png")
    vib = rep.vibration
    if vib is not None and len(vib.freq_hz):
        fig, ax = plt.subplots(figsize=(9, 4))
        ax.semilogy(vib.freq_hz[1:], vib.psd_m2_s4_per_hz[1:], lw=0.8)
        for p in vib.peaks:
            ax.annotate(p.label or f"{p.frequency:.0f} Hz", (p.frequency, p.amplitude ** 2), fontsize=7, rotation=60)
        ax.set(xlabel="frequency (Hz)", ylabel="PSD ((m/s^2)^2/Hz)",
               title=f"{title} housing acceleration (RMS {vib.rms_g:.3g} g, ISO zone {vib.iso_zone})")
        ax.grid(True, which="both", alpha=0.3)
        save(fig, "vibration_psd.png")
    hy = rep.hysteresis
    if hy is not None and len(hy.loop_torque_nm):
        fig, ax = plt.subplots(figsize=(6, 5))
        ax.plot(hy.loop_twist_arcmin, hy.loop_torque_nm, lw=0.8)
        ax.set(xlabel="twist (arcmin)", ylabel="output torque (N.m)",
               title=f"{title} hysteresis: {hy.rigidity_nm_per_arcmin:.1f} N.m/arcmin, LM {hy.lost_motion_arcmin:.3f}'")
        ax.grid(True, alpha=0.3)
        save(fig, "hysteresis.png")
    return written
