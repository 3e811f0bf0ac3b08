"""All figures of the project are drawn here (matplotlib, Agg backend, PNG files)."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ..numerics import axial_model as K  # noqa: E402

ZONE_COLORS = {"T-": "#d62728", "U": "#2ca02c", "T+": "#1f77b4"}


def draw_zones(ax, lambda_: float, v0: float, w1_range) -> None:
    """Mark Sigma (w2 = -v0) with its zones T- (w1 < -lambda), U, T+ (w1 > 0) (Fig 3)."""
    lo, hi = w1_range
    lo = min(lo, -1.2 * lambda_)
    hi = max(hi, 0.2 * lambda_)
    segs = (("T-", lo, -lambda_), ("U", -lambda_, 0.0), ("T+", 0.0, hi))
    for name, a, b in segs:
        ax.plot([a, b], [-v0, -v0], color=ZONE_COLORS[name], lw=4, alpha=0.5, solid_capstyle="butt",
                label=f"Sigma, zone {name}")
    ax.axvline(-lambda_, color="0.6", lw=0.6, ls=":")
    ax.axvline(0.0, color="0.6", lw=0.6, ls=":")


def phase_portrait(ax, tr, t_from: float | None = None, label: str | None = None, **kw) -> None:
    """(w1, w2) portrait (the plane of the paper's Fig 4), from t_from on."""
    t0 = tr.t[-1] * 0.5 if t_from is None else t_from
    s = np.linspace(t0, tr.t[-1], 4000)
    ax.plot(tr(s, 0), tr(s, 1), lw=1.2, label=label, **kw)


def plot_axial(tr, path: str) -> None:
    """Time series of w1, w2 with the sliding intervals shaded, and the phase portrait."""
    p = tr.params
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(12, 4.6), gridspec_kw={"width_ratios": [1.6, 1]})
    t_show = max(tr.t[-1] - 6 * max(p.tau, 1.0) * 2, 0.0)
    sel = tr.t >= t_show
    a1.plot(tr.t[sel], tr.w1[sel], label="w1 = -(u - u~)")
    a1.plot(tr.t[sel], tr.w2[sel], label="w2 = u' / sqrt(n psi)")
    a1.axhline(-p.v0, color="k", lw=0.7, ls="--", label="Sigma: w2 = -v0")
    stuck = np.isin(tr.mode[:-1], (K.SLIDE, K.STICK)) & sel[:-1]
    edges = np.flatnonzero(np.diff(np.concatenate([[0], stuck.astype(int), [0]])))
    for a, b in zip(edges[::2], edges[1::2], strict=False):
        a1.axvspan(tr.t[a], tr.t[min(b, tr.t.size - 1)], color="green", alpha=0.12, lw=0)
    a1.set_xlabel("dimensionless time tbar")
    a1.set_title(f"{tr.options.method}: tau={p.tau:g}, lambda={p.lambda_:g}, v0={p.v0:g} "
                 "(shaded: sliding)")
    a1.legend(loc="upper right", fontsize=8)
    draw_zones(a2, p.lambda_, p.v0, (tr.w1[sel].min(), tr.w1[sel].max()))
    phase_portrait(a2, tr, t_show, color="k")
    a2.set_xlabel("w1")
    a2.set_ylabel("w2")
    a2.set_title("phase portrait (w1, w2) and zones of Sigma")
    a2.legend(fontsize=8, loc="upper left")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
