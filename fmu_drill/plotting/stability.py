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
    """``loops``: name -> dict(freq_hz, value (complex array), label, margins) of
    :func:`fmu_drill.numerics.stability_loops.loop_gains`. Drawn in the compressed plane
    G/(1 + |G|) (a radial map that keeps the encirclements: |G| = 1 is the circle of radius
    1/2, the critical point -1 is at -1/2), coloured by frequency."""
    fig, axes = plt.subplots(1, len(loops), figsize=(6.0 * len(loops), 5.6))
    axes = np.atleast_1d(axes)
    th = np.linspace(0, 2 * np.pi, 400)
    for ax, (name, lp) in zip(axes, loops.items(), strict=True):
        g = np.asarray(lp["value"])
        f = np.asarray(lp["freq_hz"])
        z = g / (1.0 + np.abs(g))
        pts = np.column_stack([z.real, z.imag])
        from matplotlib.collections import LineCollection

        segs = np.stack([pts[:-1], pts[1:]], axis=1)
        lc = LineCollection(segs, cmap="viridis", linewidths=0.9)
        lc.set_array(f[:-1])
        ax.add_collection(lc)
        ax.plot(z.real, -z.imag, color="0.7", lw=0.4, zorder=0, label="w < 0 (mirror)")
        ax.plot(0.5 * np.cos(th), 0.5 * np.sin(th), ":", color="0.4", lw=0.8, label="|G| = 1")
        ax.plot([-0.5], [0], "x", color="tab:red", ms=11, mew=2.5, label="G = -1")
        m = lp["margins"]
        gm, pm = m.get("gain_margin"), m.get("phase_margin_deg")
        txt = ((f"gain margin {gm:.3g} at {m['gain_margin_freq_hz']:.3g} Hz"
                if gm is not None and math.isfinite(gm) else "no phase crossover") + "\n" +
               (f"phase margin {pm:.3g} deg at {m['phase_margin_freq_hz']:.3g} Hz"
                if pm is not None else "no gain crossover"))
        ax.set_xlim(-1.05, 1.05)
        ax.set_ylim(-1.05, 1.05)
        ax.set_aspect("equal")
        ax.axhline(0, color="0.6", lw=0.6)
        ax.axvline(0, color="0.6", lw=0.6)
        ax.set_title(f"{name}: {lp['label']}\n{txt}", fontsize=9)
        ax.set_xlabel("Re G/(1 + |G|)")
        ax.set_ylabel("Im G/(1 + |G|)")
        ax.legend(fontsize=7, loc="lower left")
        fig.colorbar(lc, ax=ax, label="frequency [Hz]", shrink=0.8)
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


REGIME_COLOURS = {"smooth": "tab:green", "oscillating": "gold", "stick-slip": "tab:red",
                  "bit bouncing": "tab:purple",
                  "failed": "k"}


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
    ax[0].set_title("largest real part (black line: Re s = 0)", fontsize=9)
    c = np.asarray(count, dtype=float)
    im = ax[1].pcolormesh(x, y, c, cmap="viridis", shading="nearest")
    fig.colorbar(im, ax=ax[1], label="roots with Re s > 0 (blank: not certified)")
    ax[1].set_title("number of unstable roots", fontsize=9)
    if regime is not None:
        from matplotlib.colors import ListedColormap

        labels = [k for k in REGIME_COLOURS if k in {str(v) for v in np.ravel(regime)}]
        labels += sorted({str(v) for v in np.ravel(regime)} - set(labels))
        cols = [REGIME_COLOURS.get(k, "0.5") for k in labels]
        code = np.vectorize(lambda v: labels.index(str(v)))(regime)
        ax[2].pcolormesh(x, y, code, cmap=ListedColormap(cols), vmin=-0.5,
                         vmax=len(labels) - 0.5, shading="nearest")
        for lab, c in zip(labels, cols, strict=True):
            ax[2].plot([], [], "s", color=c, ms=9, label=lab)
        ax[2].legend(fontsize=7, loc="upper right", framealpha=0.9)
        ax[2].set_title("regime of the simulation", fontsize=9)
    for a in ax:
        a.set_xlabel(xlabel)
        a.set_ylabel(ylabel)
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
