"""The figure of the two bit-rock laws compared (``law_comparison.png``), from the plain
dict of :func:`fmu_drill.studies.law_comparison.compare_laws` (matplotlib, Agg, PNG)."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

STYLE = {"rgd": dict(color="C0", marker="o", label="RGD (field preset)"),
         "vw": dict(color="C3", marker="s", label="velocity weakening")}


def plot_law_comparison(res: dict, path: str) -> None:
    x = np.asarray(res["speeds_rpm"])
    fig, axes = plt.subplots(2, 2, figsize=(11, 8), sharex=True)
    panels = (("stick_fraction", "stuck fraction of the time [-]"),
              ("period_ratio", "torsional period / (2 pi sqrt(I/C)) [-]"),
              ("peak_ratio", "peak bit speed / surface speed Omega0 [-]"))
    for ax, (key, label) in zip(axes.flat, panels, strict=False):
        for law in ("rgd", "vw"):
            ax.plot(x, res[law][key], ms=4, lw=1.2, **STYLE[law])
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    axes[0, 1].axhline(1.0, color="0.5", lw=0.8, ls=":")
    axes[0, 0].legend(fontsize=9)
    ax = axes[1, 1]  # growth rates on a log scale: where a rate is negative it is not drawn
    pos = lambda v: np.where(np.asarray(v) > 0, v, np.nan)  # noqa: E731
    ax.semilogy(x, pos(res["rgd_axial_growth"]), color="C0", lw=1.4,
                label="RGD, axial (delay) mode")
    ax.semilogy(x, pos(res["rgd_torsional_growth"]), color="C0", lw=1.0, ls="--",
                label="RGD, torsional mode")
    ax.semilogy(x, pos(res["vw_growth_closed"]), color="C3", lw=1.4,
                label="VW, closed form tq (mu_s - mu_c)/(2 ws) exp(-omega0/ws)")
    chk = res["vw_growth_check"]
    ax.semilogy([float(k) for k in chk], [g["measured"] for g in chk.values()], "k+", ms=9,
                label="VW, measured in simulations")
    if res.get("rgd_loses_stability_rpm"):
        ax.axvline(res["rgd_loses_stability_rpm"], color="C0", lw=0.8, ls=":",
                   label=f"RGD axial mode stable above {res['rgd_loses_stability_rpm']:.2f} "
                   "rpm")
    ax.set_ylabel("growth rate of steady rotation Re s > 0 [1/s]")
    ax.legend(fontsize=8, loc="lower left")
    ax.grid(alpha=0.3)
    for a in axes[1]:
        a.set_xlabel("surface speed Omega0 [rev/min]")
    fig.suptitle(f"Bit-rock laws on one BHA ({res['preset']}: I, C, W0, R): VW mu_s = "
                 f"{res['mu_s']:.4f}, mu_c = {res['mu_c']:.4f}, omega_s = {res['omega_s']:g} "
                 f"rad/s; 2 pi sqrt(I/C) = {res['torsional_period_s']:.3f} s")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
