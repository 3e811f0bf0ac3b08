"""Figures of the stability of steady drilling (docs/stability.md).

* :func:`plot_roots`: the characteristic roots in the complex plane (real part against
  frequency), the unstable half-plane shaded, the rightmost root marked, the certified count
  in the title;
* :func:`plot_nyquist`: Nyquist diagrams of the axial and the torsional loop (open-loop
  transfer functions of :func:`fmu_drill.numerics.stability_loops.loop_gains`) with the
  critical point -1;
* :func:`plot_stability_map`: the largest real part over a grid of two parameters beside the
  number of unstable roots.
"""

from __future__ import annotations

import math

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


def plot_roots(result: dict, path, title: str = "") -> None:
    """``result``: the JSON of ``fmu-drill stability`` (roots, unstable_count, certified,
    fmax_hz, re_min)."""
    roots = result["roots"]
    re = np.array([r["re"] for r in roots])
    f = np.array([r["freq_hz"] for r in roots])
    fig, ax = plt.subplots(figsize=(7.5, 5.2))
    lo = min(result.get("re_min", -2.0), float(re.min()) if re.size else -1.0)
    hi = max(1.0, 1.15 * float(re.max()) if re.size else 1.0)
    ax.axvspan(0.0, hi, color="tab:red", alpha=0.08, label="unstable (Re s > 0)")
    ax.axvline(0.0, color="0.3", lw=0.8)
    st = re > 0
    ax.plot(re[~st], f[~st], "o", color="tab:blue", ms=5, label="stable roots")
    ax.plot(re[st], f[st], "o", color="tab:red", ms=6, label="unstable roots")
    if re.size:
        ax.plot(re[0], f[0], "*", color="k", ms=14, mfc="none",
                label=f"rightmost: {re[0]:.4g} 1/s at {f[0]:.4g} Hz")
    ax.set_xlim(lo - 0.05 * (hi - lo), hi)
    ax.set_ylim(0.0, result["fmax_hz"])
    ax.set_xlabel("Re s [1/s] (growth rate)")
    ax.set_ylabel("Im s / 2 pi [Hz]")
    cert = "certified" if result["certified"] else f"NOT certified: {result.get('reason')}"
    ax.set_title((title + "\n" if title else "") +
                 f"{result['unstable_count']} roots with Re s > 0 below "
                 f"{result['fmax_hz']:g} Hz ({cert})", fontsize=9)
    ax.legend(fontsize=8, loc="upper left")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def plot_nyquist(loops: dict, path, title: str = "") -> None:
    """``loops``: name -> dict(freq_hz, value (complex array), margins dict) of
    :func:`fmu_drill.numerics.stability_loops.loop_gains`."""
    fig, axes = plt.subplots(1, len(loops), figsize=(6.2 * len(loops), 5.4))
    axes = np.atleast_1d(axes)
    for ax, (name, lp) in zip(axes, loops.items(), strict=True):
        g = np.asarray(lp["value"])
        ax.plot(g.real, g.imag, color="tab:blue", lw=1.2, label="G(i w), w > 0")
        ax.plot(g.real, -g.imag, color="tab:blue", lw=0.6, ls="--", alpha=0.6, label="w < 0")
        ax.plot([-1], [0], "x", color="tab:red", ms=10, mew=2, label="-1")
        m = lp["margins"]
        gm = m.get("gain_margin")
        pm = m.get("phase_margin_deg")
        txt = (f"gain margin {gm:.3g}" if gm is not None and math.isfinite(gm) else
               "no phase crossover") + ", " + (
            f"phase margin {pm:.3g} deg" if pm is not None else "no gain crossover")
        r = max(2.0, min(50.0, float(np.nanpercentile(np.abs(g), 90))))
        ax.set_xlim(-r, r)
        ax.set_ylim(-r, r)
        ax.set_aspect("equal")
        ax.axhline(0, color="0.6", lw=0.6)
        ax.axvline(0, color="0.6", lw=0.6)
        ax.set_title(f"{name}: {lp['label']}\n{txt}", fontsize=9)
        ax.set_xlabel("Re G")
        ax.set_ylabel("Im G")
        ax.legend(fontsize=8, loc="lower left")
        ax.grid(alpha=0.3)
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def plot_stability_map(x, y, rmax, count, path, xlabel: str, ylabel: str,
                       title: str = "", regime=None) -> None:
    """The largest real part [1/s] and the number of unstable roots over the grid x (columns)
    by y (rows); ``regime`` (optional, same shape, strings) beside them."""
    n = 3 if regime is not None else 2
    fig, ax = plt.subplots(1, n, figsize=(5.6 * n, 4.8))
    rmax = np.asarray(rmax, dtype=float)
    lim = max(1e-6, float(np.nanmax(np.abs(rmax))))
    im = ax[0].pcolormesh(x, y, rmax, cmap="RdBu_r", vmin=-lim, vmax=lim, shading="nearest")
    ax[0].contour(x, y, rmax, levels=[0.0], colors="k", linewidths=1.2)
    fig.colorbar(im, ax=ax[0], label="largest Re s [1/s]")
    ax[0].set_title("rightmost root (0: black line)", fontsize=9)
    c = np.asarray(count, dtype=float)
    im = ax[1].pcolormesh(x, y, c, cmap="viridis", shading="nearest")
    fig.colorbar(im, ax=ax[1], label="roots with Re s > 0 (certified; NaN: not)")
    ax[1].set_title("number of unstable roots", fontsize=9)
    if regime is not None:
        labels = sorted({str(v) for v in np.ravel(regime)})
        code = np.vectorize(lambda v: labels.index(str(v)))(regime)
        im = ax[2].pcolormesh(x, y, code, cmap="tab10", vmin=0, vmax=9, shading="nearest")
        for k, lab in enumerate(labels):
            ax[2].plot([], [], "s", color=plt.cm.tab10(k), label=lab)
        ax[2].legend(fontsize=7, loc="upper right")
        ax[2].set_title("regime of the simulation", fontsize=9)
    for a in ax:
        a.set_xlabel(xlabel)
        a.set_ylabel(ylabel)
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
