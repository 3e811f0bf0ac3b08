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


MARKS = {"hopf": ("o", "C2"), "fold": ("s", "C3"), "torus": ("D", "C3"),
         "period doubling": ("v", "C4"), "branch point": ("P", "C5"),
         "grazing": ("X", "0.3"), "sliding entry": ("X", "0.3"), "starts to stick": ("*", "C1")}
MEASURES = {"w2_max": "max w2 over the cycle", "min_bit_speed": "min of omega0 + phi' (bit speed)"}


def plot_branch(d: dict, path: str) -> None:
    """One figure for every branch (``analyzers.branch.Branch.plot``): period, the orbit's own
    measure (``d['measure']`` = (name, values): max w2 of the axial cycle, min bit speed of
    the coupled one) and the largest non-trivial multiplier against the parameter; stable
    solid, unstable dashed; the located points (``special``: (label, value, period, measure))
    marked, the threshold as a dotted line."""
    p, stable = np.asarray(d["p"]), np.asarray(d["stable"], dtype=bool)  # in curve order
    name, mvals = d.get("measure") or (None, None)
    panels = [("period", np.asarray(d["period"]), "period T")]
    if name is not None:
        panels.append((name, np.asarray(mvals), MEASURES.get(name, name)))
    panels.append(("max_multiplier", np.asarray(d["max_multiplier"]),
                   "largest non-trivial |multiplier|"))
    fig, axes = plt.subplots(1, len(panels), figsize=(5 * len(panels), 4.4))
    for ax, (_, y, yl) in zip(axes, panels, strict=True):
        _stability_line(ax, p, y, stable, "C0", "branch")
        ax.plot(p, y, ".", ms=2.5, color="C0", alpha=0.5)
        ax.set_xlabel(LABELS.get(d["param"], d["param"]))
        ax.set_ylabel(yl)
        ax.grid(alpha=0.3)
    seen = set()
    for label, x, period, meas in d.get("special", []):
        mk, col = MARKS.get(label, ("^", "C6"))
        if not np.isfinite(x):
            continue
        axes[0].plot(x, period, mk, color=col, ms=7,
                     label=f"{label} {x:.5f}" if label not in seen else None)
        if name is not None and np.isfinite(meas):
            axes[1].plot(x, meas, mk, color=col, ms=7)
        axes[-1].axvline(x, color=col, ls=":", lw=1.0)
        seen.add(label)
    thr = d.get("threshold")
    if thr is not None and np.isfinite(thr):
        for ax in axes:
            ax.axvline(thr, color="C1", lw=1, ls=":")
        axes[0].plot([], [], ":", color="C1", label=f"threshold {thr:.4f}")
    axes[-1].axhline(1.0, color="0.4", lw=0.8)
    axes[0].legend(fontsize=8)
    fig.suptitle(d["title"], fontsize=10)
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
