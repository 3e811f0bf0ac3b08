"""Harmonic balance: error against the number of harmonics K (log-log) and orbits for a few K
over the true cycle (analyzers/dfm.py, analyzers/harmonic_balance.py)."""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np

ERRORS = (("period_error", "period (relative)"), ("orbit_max_error_w2", "max |w2 - w2_ref|"),
          ("orbit_rms_error_w2", "RMS w2 error"), ("orbit_max_error_w1", "max |w1 - w1_ref|"),
          ("mean_w2_error", "|mean w2 error|"))


def plot_hb_error(res, orbits: dict | None, reference, path, n_orbits: int = 4) -> None:
    """Left: errors of every converged K of ``res.diagnostics['error_vs_k']`` against K;
    right: the orbits (w1, w2) of ``n_orbits`` values of K over the reference cycle."""
    rows = [r for r in res.diagnostics.get("error_vs_k", []) if r.get("converged")
            and "period_error" in r]
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(12, 5))
    law = res.diagnostics.get("law", "?")
    stiff = (f"eps = {res.diagnostics.get('eps'):g}" if law == "smooth"
             else f"kappa = {res.diagnostics.get('kappa'):g}")
    if rows:
        K = np.array([r["K"] for r in rows], dtype=float)
        for key, label in ERRORS:
            e = np.array([max(r[key], 1e-16) for r in rows])
            ax.loglog(K, e, "o-", label=label)
        for slope, ls in ((-1, ":"), (-2, "--")):
            ax.loglog(K, 0.5 * K**slope, "k" + ls, lw=0.8, label=f"K^{slope}")
    ax.set_xlabel("harmonics K")
    ax.set_ylabel("error against the reference cycle")
    ax.set_title(f"harmonic balance (AFT), law {law}, {stiff}")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    if reference is not None and reference.converged:
        bx.plot(reference.orbit_w1, reference.orbit_w2, "k-", lw=2.5, alpha=0.5,
                label=f"reference ({reference.analyzer}, {reference.options.get('method')})")
    if orbits:
        ks = sorted(orbits)
        pick = ks if len(ks) <= n_orbits else [ks[i] for i in
                                               np.linspace(0, len(ks) - 1, n_orbits).astype(int)]
        for k in pick:
            _, w1, w2 = orbits[k]
            bx.plot(w1, w2, lw=1.0, label=f"K = {k}")
    p = res.params
    if p:
        bx.axhline(-p["v0"], color="gray", lw=0.6)
        bx.axvline(0.0, color="gray", lw=0.6, ls=":")
        bx.axvline(-p["lambda_"], color="gray", lw=0.6, ls=":")
        bx.set_title(f"tau = {p['tau']:g}, lambda = {p['lambda_']:g}, v0 = {p['v0']:g}")
    bx.set_xlabel("w1")
    bx.set_ylabel("w2")
    bx.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
