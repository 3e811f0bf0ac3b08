"""Figures of the coupled model: time series of the bit speed and the axial velocity."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ..physics.coupled import OFF_BOTTOM_MODES, STUCK_MODES  # noqa: E402


def _shade(ax, tr, modes, color, t0, t1, label):
    m = np.isin(tr.mode[:-1], modes) & (tr.t[:-1] >= t0) & (tr.t[:-1] <= t1)
    edges = np.flatnonzero(np.diff(np.concatenate([[0], m.astype(int), [0]])))
    for i, (a, b) in enumerate(zip(edges[::2], edges[1::2], strict=False)):
        ax.axvspan(tr.t[a], tr.t[min(b, tr.t.size - 1)], color=color, alpha=0.18, lw=0,
                   label=label if i == 0 else None)


def _series(ax_w, ax_u, tr, t0, t1, npts=6000):
    p = tr.params
    s = np.linspace(t0, t1, npts)
    ax_w.plot(s, p.omega0 + tr(s, "phip"), color="C0", lw=0.9, label="bit speed omega0 + phi'")
    ax_w.axhline(p.omega0, color="k", lw=0.6, ls="--", label="omega0")
    ax_u.plot(s, p.v0 + tr(s, "up"), color="C1", lw=0.9, label="axial velocity v0 + u'")
    ax_u.axhline(p.v0, color="k", lw=0.6, ls="--", label="v0")
    ax_u.axhline(0.0, color="0.5", lw=0.6, ls=":")
    for ax in (ax_w, ax_u):
        _shade(ax, tr, list(STUCK_MODES), "red", t0, t1, "stuck")
        _shade(ax, tr, list(OFF_BOTTOM_MODES), "purple", t0, t1, "off bottom")
        ax.set_xlim(t0, t1)
    ax_u.set_xlabel("dimensionless time tau = t sqrt(C/I)")
    ax_w.set_ylabel("Phi' t*")
    ax_u.set_ylabel("U' t*/L*")


def plot_coupled(tr, path: str, metrics=None, title: str | None = None,
                 zoom_periods: float = 8.0) -> None:
    """Whole run (both time scales of the transient) and a zoom on the settled end."""
    p = tr.params
    fig, ax = plt.subplots(2, 2, figsize=(13, 6.5), sharex="col",
                           gridspec_kw={"width_ratios": [1.5, 1]})
    t_end = float(tr.t[-1])
    _series(ax[0, 0], ax[1, 0], tr, float(tr.t[0]), t_end)
    per = 2 * np.pi
    if metrics is not None and np.isfinite(metrics.period_torsional):
        per = max(metrics.period_torsional, metrics.period_axial
                  if np.isfinite(metrics.period_axial) else 0.0)
    z0 = max(float(tr.t[0]), t_end - zoom_periods * per)
    _series(ax[0, 1], ax[1, 1], tr, z0, t_end)
    ax[0, 0].legend(loc="upper right", fontsize=7)
    ax[1, 0].legend(loc="upper right", fontsize=7)
    law = tr.law
    values = ", ".join(f"{k.rstrip('_')}={v:g}" for k, v in p.to_dict().items())
    head = f"{title + ': ' if title else ''}{law.name if law.name != 'rgd' else ''} {values}"
    if metrics is not None:
        head += (f"\nregime: {metrics.regime} ({metrics.regime_detail}); SSI={metrics.ssi:.3g}, "
                 f"freq axial={metrics.freq_axial:.4g}, torsional={metrics.freq_torsional:.4g}"
                 " (x natural)")
    fig.suptitle(head, fontsize=9)
    ax[0, 1].set_title("settled end (zoom)", fontsize=9)
    ax[0, 0].set_title("whole run", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
