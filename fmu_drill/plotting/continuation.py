"""Figures of the continuation studies, drawn from plain arrays (matplotlib, Agg, PNG)."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

LABELS = {"tau": "delay taubar", "lambda": "bluntness lambda", "v0": "velocity vbar0",
          "omega0": "top-drive speed omega0"}


def _runs(mask):
    """(start, stop) index ranges of equal values of a boolean array."""
    if mask.size == 0:
        return []
    cut = np.flatnonzero(np.diff(mask.astype(int))) + 1
    edges = np.concatenate([[0], cut, [mask.size]])
    return [(a, b) for a, b in zip(edges[:-1], edges[1:], strict=True)]


def _stability_line(ax, x, y, stable, color, label=None):
    """Solid where stable, dashed where not (segments joined at the changes)."""
    first = {True: True, False: True}
    for a, b in _runs(stable):
        s = bool(stable[a])
        lo, hi = max(a - 1, 0), b
        ax.plot(x[lo:hi], y[lo:hi], color=color, lw=1.6 if s else 1.1, ls="-" if s else "--",
                label=(f"{label} ({'stable' if s else 'unstable'})"
                       if label and first[s] else None))
        first[s] = False


def plot_branch(d: dict, path: str) -> None:
    """Period, amplitude and largest non-trivial multiplier along a branch, with the Hopf
    point, the folds and the threshold."""
    p, stable = d["p"], d["stable"]
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.4))
    xl = LABELS.get(d["param"], d["param"])
    for ax, key, yl in zip(axes, ("period", "w2_max", "max_multiplier"),
                           ("period T", "max w2 over the cycle",
                            "largest non-trivial |multiplier|"), strict=True):
        _stability_line(ax, p, d[key], stable, "C0", "branch")
        ax.plot(p, d[key], ".", ms=2.5, color="C0", alpha=0.5)
        ax.set_xlabel(xl)
        ax.set_ylabel(yl)
        ax.grid(alpha=0.3)
    for f in d["folds"]:
        axes[0].plot(f[0], f[1], "s", color="C3", ms=7, label=f"fold {f[0]:.5f}")
        axes[1].plot(f[0], f[2], "s", color="C3", ms=7)
    if d.get("hopf"):
        axes[0].plot(*d["hopf"], "o", color="C2", ms=7, label=f"Hopf {d['hopf'][0]:.5f}")
    if d.get("threshold") is not None and np.isfinite(d["threshold"]):
        for ax in axes:
            ax.axvline(d["threshold"], color="C1", lw=1, ls=":")
        axes[0].plot([], [], ":", color="C1", label=f"threshold {d['threshold']:.4f}")
    axes[2].axhline(1.0, color="0.4", lw=0.8)
    axes[0].legend(fontsize=8)
    fig.suptitle(f"Continuation of the axial cycle in {d['param']} ({d['title']})")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_fig9_branch(tau, period, stable, slope: dict, path: str, title: str) -> None:
    """Fig 9 from a branch: T against taubar with the fitted slope-one line."""
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(11, 4.4))
    _stability_line(a1, tau, period, stable, "C0", "branch")
    if slope.get("slope_points"):
        c = slope["period_minus_tau_mean"]
        x = np.array([tau.min(), tau.max()])
        a1.plot(x, x + c, ":", color="C3",
                label=f"T = tau + {c:.6f}  (mean slope on [{slope['slope_lo']:g}, "
                      f"{slope['slope_hi']:g}]: {slope['slope_mean']:.7f})")
    a1.set_xlabel("delay taubar")
    a1.set_ylabel("period T")
    a1.legend(fontsize=8)
    a1.grid(alpha=0.3)
    _stability_line(a2, tau, period - tau, stable, "C0")
    a2.set_xlabel("delay taubar")
    a2.set_ylabel("T - taubar")
    a2.grid(alpha=0.3)
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_threshold_curve(curves: list, path: str) -> None:
    """taubar* against lambda/vbar0 (and the Hopf delay) for each curve dict (lambda, v0,
    threshold_tau, hopf_tau, folds, label): by the scaling symmetry the threshold depends on
    lambda/vbar0 only, so points of different vbar0 at one ratio must coincide. Right: the
    threshold over lambda/vbar0."""
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(12, 4.6))
    marks = "os^Dv"
    for k, c in enumerate(curves):
        lam = np.asarray(c["lambda"], dtype=float)
        v0 = np.asarray(c.get("v0", np.ones_like(lam)), dtype=float) * np.ones_like(lam)
        thr = np.asarray(c["threshold_tau"], dtype=float)
        x = lam / v0
        for j, v in enumerate(np.unique(v0)):
            sel = v0 == v
            o = np.argsort(x[sel])
            lab = f"{c['label']}, vbar0 = {v:g}"
            a1.plot(x[sel][o], thr[sel][o], marks[j % 5] + ("-" if j == 0 else ""),
                    color=f"C{k}", mfc="none" if j else None, ms=7 if j else 5,
                    label=f"threshold taubar* ({lab})")
            a2.plot(x[sel][o], thr[sel][o] / x[sel][o], marks[j % 5] + ("-" if j == 0 else ""),
                    color=f"C{k}", mfc="none" if j else None, ms=7 if j else 5, label=lab)
        o = np.argsort(x)
        a1.plot(x[o], np.asarray(c["hopf_tau"])[o], "x:", color=f"C{k}",
                label=f"Hopf pi/sqrt(2) ({c['label']})")
        for xi, folds in zip(x, c.get("folds", [[]] * x.size), strict=True):
            for f in folds:
                a1.plot(xi, f, "s", color="C3", mfc="none", ms=9)
        if any(c.get("folds", [])):
            a1.plot([], [], "s", color="C3", mfc="none", label="fold of the branch")
    a1.set_xlabel("lambda / vbar0")
    a1.set_ylabel("delay taubar")
    a1.set_title("Bounded stable cycles between the Hopf delay and taubar*")
    a2.set_xlabel("lambda / vbar0")
    a2.set_ylabel("taubar* / (lambda / vbar0)")
    a2.set_title("threshold over lambda/vbar0")
    for ax in (a1, a2):
        ax.legend(fontsize=8)
        ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_coupled_branch(d: dict, path: str) -> None:
    """Coupled-model branch in omega0: period, largest multiplier, minimum bit speed; stable
    solid, unstable dashed; located points as vertical lines (``marks``: (omega0, label,
    colour); or the keys ``loses_stability``, ``starts_to_stick``)."""
    w, stable = np.asarray(d["omega0"]), np.asarray(d["stable"], dtype=bool)
    order = np.argsort(w)
    w, stable = w[order], stable[order]
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.6))
    for ax, key, yl in zip(axes, ("period", "max_multiplier", "min_bit_speed"),
                           ("period T (tau units)", "largest non-trivial |multiplier|",
                            "min of omega0 + phi' (bit speed)"), strict=True):
        y = np.asarray(d[key], dtype=float)[order]
        _stability_line(ax, w, y, stable, "C0", "branch")
        ax.plot(w[stable], y[stable], ".", color="C0", ms=4)
        ax.plot(w[~stable], y[~stable], "x", color="C3", ms=4)
        ax.set_xlabel(LABELS["omega0"])
        ax.set_ylabel(yl)
        ax.grid(alpha=0.3)
    axes[1].axhline(1.0, color="0.4", lw=0.8)
    axes[2].axhline(0.0, color="0.4", lw=0.8)
    marks = list(d.get("marks") or [])
    for x, lab, col in ((d.get("loses_stability"), "loses stability", "C3"),
                        (d.get("starts_to_stick"), "starts to stick", "C1")):
        if x is not None and not any(abs(x - m[0]) < 1e-12 for m in marks):
            marks.append((x, lab, col))
    for x, lab, col in marks:
        if x is not None and np.isfinite(x):
            for ax in axes:
                ax.axvline(x, color=col, ls=":", lw=1.2)
            axes[0].plot([], [], ":", color=col, label=f"{lab} {x:.5f}")
    axes[0].legend(fontsize=8)
    fig.suptitle(d.get("title", "coupled-model cycle continued in omega0"), fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
