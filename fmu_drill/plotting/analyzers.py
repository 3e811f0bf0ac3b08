"""Figures of the analyzers: a result (orbit, zones, multipliers) and the paper's Figs 4, 7-9."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from .axial import draw_zones  # noqa: E402


def _multipliers(ax, mu, label=None, **kw) -> None:
    th = np.linspace(0, 2 * np.pi, 400)
    ax.plot(np.cos(th), np.sin(th), color="0.5", lw=0.8)
    ax.plot(mu.real, mu.imag, "x", label=label, **kw)
    ax.axhline(0, color="0.85", lw=0.5)
    ax.axvline(0, color="0.85", lw=0.5)
    ax.set_aspect("equal")
    ax.set_xlabel("Re mu")
    ax.set_ylabel("Im mu")


def plot_analysis(res, path: str) -> None:
    """Orbit in (w1, w2) with the zones of Sigma, time series, multipliers if any."""
    p = res.params
    axial = all(k in p for k in ("tau", "lambda_", "v0"))  # else another model's orbit
    n = 3 if res.multipliers is not None else 2
    fig, axes = plt.subplots(1, n, figsize=(5 * n, 4.4))
    a0, a1 = axes[0], axes[1]
    if res.orbit_t.size:
        if axial:
            draw_zones(a0, p["lambda_"], p["v0"], (res.orbit_w1.min(), res.orbit_w1.max()))
            a1.axhline(-p["v0"], color="k", ls="--", lw=0.7)
        a0.plot(res.orbit_w1, res.orbit_w2, "k", lw=1.2)
        a1.plot(res.orbit_t, res.orbit_w1, label="w1 = -(u - u~)")
        a1.plot(res.orbit_t, res.orbit_w2, label="w2 = u'/sqrt(n psi)")
        a1.legend(fontsize=8)
    a0.set_xlabel("w1")
    a0.set_ylabel("w2")
    if axial:
        a0.set_title(f"{res.analyzer}: tau={p['tau']:g}, lambda={p['lambda_']:g}, "
                     f"v0={p['v0']:g}")
    else:
        a0.set_title(f"{res.analyzer}: " + ", ".join(
            f"{k}={v:g}" for k, v in p.items() if isinstance(v, (int, float)))[:70], fontsize=9)
    a1.set_xlabel("t over one period")
    status = f"T = {res.period:.10g}" if res.converged else f"not converged: {res.reason}"
    a1.set_title(status[:70], fontsize=9)
    if res.multipliers is not None:
        _multipliers(axes[2], res.multipliers, color="C3")
        axes[2].set_title(f"Floquet multipliers ({res.trivial_multipliers()} at 1)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_fig4(res, events, path: str) -> None:
    """Fig 4: a limit cycle in the (w1, w2) plane with the zones T-, U, T+ and its events."""
    p = res.params
    fig, ax = plt.subplots(figsize=(6.5, 5))
    draw_zones(ax, p["lambda_"], p["v0"], (res.orbit_w1.min(), res.orbit_w1.max()))
    ax.plot(res.orbit_w1, res.orbit_w2, "k", lw=1.4, label=f"cycle, T = {res.period:.6f}")
    for name, (w1, w2) in events.items():
        ax.plot(w1, w2, "o", ms=6)
        ax.annotate(name, (w1, w2), textcoords="offset points", xytext=(6, 6), fontsize=9)
    ax.set_xlabel("w1")
    ax.set_ylabel("w2")
    ax.set_title(f"Fig 4: limit cycle, tau={p['tau']:g}, lambda={p['lambda_']:g}, "
                 f"v0={p['v0']:g}")
    ax.legend(fontsize=8, loc="upper left")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_fig7(orbits, path: str, title: str) -> None:
    """Fig 7: coexisting cycles (label, w1, w2, bold) from different initial data."""
    fig, ax = plt.subplots(figsize=(6.5, 5))
    lam = orbits[0][3]
    draw_zones(ax, lam, orbits[0][4], (min(o[1].min() for o in orbits),
                                       max(o[1].max() for o in orbits)))
    for label, w1, w2, _lam, _v0, bold in orbits:
        ax.plot(w1, w2, lw=2.4 if bold else 1.0, color="k" if bold else None, label=label)
    ax.set_xlabel("w1")
    ax.set_ylabel("w2")
    ax.set_title(title, fontsize=10)
    ax.legend(fontsize=7, loc="upper left")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_fig8(mu_constrained, mu_free, path: str, title: str) -> None:
    """Fig 8: multipliers in the complex plane with the unit circle, with and without (34)."""
    fig, axes = plt.subplots(1, 2, figsize=(11, 5))
    for ax, mu, name in ((axes[0], mu_free, "without (34)"),
                         (axes[1], mu_constrained, "with (34)")):
        _multipliers(ax, mu, color="C0")
        n1 = int(np.sum(np.abs(mu - 1) < 1e-6))
        ax.set_title(f"{name}: {mu.size} multipliers, {n1} at 1")
        ins = ax.inset_axes([0.08, 0.08, 0.35, 0.35])
        ins.plot(mu.real, mu.imag, "x", ms=3)
        ins.set_xlim(-0.02, 0.12)
        ins.set_ylim(-0.02, 0.02)
        ins.set_title("zoom near 0", fontsize=7)
        ins.tick_params(labelsize=6)
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_fig9(taus, periods, labels, path: str, title: str) -> None:
    """Fig 9: periods of several cycles against the delay, with the line T = tau + c."""
    fig, (a0, a1) = plt.subplots(1, 2, figsize=(11, 4.6))
    for T, lab in zip(periods, labels, strict=True):
        a0.plot(taus, T, "o-", ms=4, label=lab)
    ok = np.isfinite(periods[0])
    c = np.nanmean(periods[0][ok] - taus[ok])
    a0.plot(taus, taus + c, "k:", lw=1, label=f"T = tau + {c:.4f}")
    a0.set_xlabel("delay tau")
    a0.set_ylabel("period T")
    a0.legend(fontsize=7)
    a0.set_title(title, fontsize=10)
    for T, lab in zip(periods, labels, strict=True):
        a1.plot(0.5 * (taus[1:] + taus[:-1]), np.diff(T) / np.diff(taus) - 1, "o-", ms=4,
                label=lab)
    a1.set_xlabel("delay tau")
    a1.set_ylabel("dT/dtau - 1 (finite differences)")
    a1.set_yscale("symlog", linthresh=1e-10)
    a1.set_title("deviation of the slope from 1")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
