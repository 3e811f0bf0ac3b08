"""Regime map: a two-parameter grid coloured by the drilling regime, with SSI contours.

Plain arrays in (the sweep file is read by :mod:`fmu_drill.studies.regime_map`): grid values
``x`` (n_x) and ``y`` (n_y), labels ``regime[j, i]`` at (x[i], y[j]) (None: failed or
missing), the stick-slip severity ``ssi[j, i]`` (nan where unknown).
"""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.colors import ListedColormap  # noqa: E402
from matplotlib.patches import Patch  # noqa: E402

# regime label -> (colour, legend text); order = legend order
REGIME_STYLE = {
    "stick-slip": ("#d7301f", "stick-slip"),
    "bit-bouncing": ("#7a0177", "bit bouncing"),
    "torsional-oscillation": ("#fdae61", "torsional oscillation (no stick)"),
    "anti-resonance": ("#2c7fb8", "anti-resonance"),
    "equilibrium": ("#1a9850", "steady drilling"),
    "unbounded": ("#252525", "unbounded"),
}
FAILED = ("#d9d9d9", "failed point")
SSI_LEVELS = (0.1, 0.25, 0.5, 1.0, 2.0)


def _edges(v: np.ndarray, log: bool) -> np.ndarray:
    """Cell edges around grid values (midpoints; geometric midpoints on a log axis)."""
    v = np.asarray(v, dtype=float)
    if v.size == 1:
        d = 0.5 * abs(v[0]) if v[0] else 0.5
        return np.array([v[0] / 1.5, v[0] * 1.5]) if log else np.array([v[0] - d, v[0] + d])
    w = np.log(v) if log else v
    mid = 0.5 * (w[1:] + w[:-1])
    e = np.concatenate([[w[0] - (mid[0] - w[0])], mid, [w[-1] + (w[-1] - mid[-1])]])
    return np.exp(e) if log else e


def plot_regime_map(x, y, regime, ssi, path: str, *, xlabel: str = "", ylabel: str = "",
                    title: str | None = None, xlog: bool = False, ylog: bool = False,
                    markers: list[tuple[float, float, str]] | None = None,
                    note: str | None = None, failed_label: str | None = None) -> dict:
    """Draw the map to ``path`` (PNG); return the count of points per regime."""
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    regime = np.asarray(regime, dtype=object)
    ssi = np.asarray(ssi, dtype=float)
    names = list(REGIME_STYLE)
    extra = sorted({str(r) for r in regime.ravel() if r is not None and r not in REGIME_STYLE})
    names += extra
    colours = [REGIME_STYLE[n][0] if n in REGIME_STYLE else "#969696" for n in names]
    code = np.full(regime.shape, len(names), dtype=float)  # failed/missing
    for k, n in enumerate(names):
        code[regime == n] = k
    cmap = ListedColormap(colours + [FAILED[0]])
    fig, ax = plt.subplots(figsize=(8.2, 6.0), constrained_layout=True)
    ax.pcolormesh(_edges(x, xlog), _edges(y, ylog), code, cmap=cmap, vmin=-0.5,
                  vmax=len(names) + 0.5, shading="flat", edgecolors="white", linewidth=0.3)
    counts = {n: int(np.sum(regime == n)) for n in names}
    counts["failed"] = int(np.sum(code == len(names)))
    # SSI contours (log-scaled field so the levels spread; masked where unknown)
    if x.size >= 2 and y.size >= 2 and np.isfinite(ssi).sum() >= 4:
        z = np.ma.masked_invalid(np.log10(np.clip(ssi, 1e-4, None)))
        levels = [lv for lv in SSI_LEVELS if z.min() < np.log10(lv) < z.max()]
        if levels:
            cs = ax.contour(x, y, z, levels=np.log10(levels), colors="k", linewidths=1.0,
                            linestyles="-")
            ax.clabel(cs, fmt={np.log10(lv): f"SSI {lv:g}" for lv in levels}, fontsize=8,
                      inline=True)
    for mx, my, label in markers or ():
        ax.plot(mx, my, marker="*", ms=15, color="white", mec="k", mew=1.0, zorder=5)
        ax.annotate(label, (mx, my), xytext=(7, 7), textcoords="offset points", fontsize=9,
                    fontweight="bold", color="k",
                    bbox={"boxstyle": "round,pad=0.2", "fc": "white", "ec": "none",
                          "alpha": 0.8})
    if xlog:
        ax.set_xscale("log")
    if ylog:
        ax.set_yscale("log")
    ax.set_xlim(_edges(x, xlog)[[0, -1]])
    ax.set_ylim(_edges(y, ylog)[[0, -1]])
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    if title:
        fig.suptitle(title, fontsize=12)
    handles = [Patch(color=colours[k], label=f"{REGIME_STYLE[n][1] if n in REGIME_STYLE else n}"
                     f" ({counts[n]})") for k, n in enumerate(names) if counts[n]]
    if counts["failed"]:
        handles.append(Patch(color=FAILED[0], label=f"{failed_label or FAILED[1]} "
                             f"({counts['failed']})"))
    handles.append(plt.Line2D([], [], color="k", lw=1.0,
                              label="SSI contours: (max - min)/(2 mean)\nof the bit speed"))
    if note:
        handles.append(Patch(color="none", label=note))
    ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8.5,
              frameon=False, title="regime (points)", title_fontsize=9)
    fig.savefig(path, dpi=130)
    plt.close(fig)
    return counts
