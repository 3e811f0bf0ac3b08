"""Figures of the drilling system with a distributed string (docs/string.md, docs/fmi.md).

* :func:`plot_string_system`: bit, string-bottom and top-drive speeds, torques, weight on
  bit, ROP against time (a record with the columns of ``numerics.drilling_system.RECORD``);
* :func:`plot_reflection`: measured |R| at the top against frequency beside the analytic
  |(Zc - Z)/(Zc + Z)| of each controller;
* :func:`plot_comparison`: SSI, stick fraction, ROP and MSE against the surface set-point.
"""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ..physics.coupled import stuck_flags  # noqa: E402

COLORS = {"stiff": "C3", "softspeed": "C0", "ztorque": "C2"}


def plot_string_system(res, path, title: str = "", window: tuple[float, float] | None = None
                       ) -> None:
    """Speeds, torques, weight on bit and ROP of a drilling-system record against time [s].

    res: has ``t`` and ``res[column]`` for omega_top, omega_string_bottom, omega_bit,
    torque_top, torque_bit, tau_motor, wob, rop, mode, and optionally force_bottom (the axial
    string's force on the bit) and, with a mud motor, motor_dp and omega_motor (a fifth panel:
    the motor's differential pressure and its speed); window: (t0, t1) to draw (default all).
    """
    t = np.asarray(res.t)
    sel = np.ones(t.size, bool) if window is None else (t >= window[0]) & (t <= window[1])
    t = t[sel]
    data = getattr(res, "data", {})
    motor = "motor_dp" in data and "omega_motor" in data
    fig, ax = plt.subplots(5 if motor else 4, 1, figsize=(9, 11.5 if motor else 9.5),
                           sharex=True)
    rpm = 30.0 / np.pi
    ax[0].plot(t, res["omega_top"][sel] * rpm, lw=1.0, color="k", label="top drive")
    ax[0].plot(t, res["omega_string_bottom"][sel] * rpm, lw=0.8, color="C1",
               label="string bottom")
    ax[0].plot(t, res["omega_bit"][sel] * rpm, lw=0.8, color="C0", label="bit")
    ax[0].set_ylabel("speed [rpm]")
    ax[0].legend(loc="upper right", fontsize=8)
    ax[1].plot(t, res["torque_top"][sel] / 1e3, lw=0.8, label="string at surface")
    ax[1].plot(t, res["tau_motor"][sel] / 1e3, lw=0.8, label="top-drive motor")
    ax[1].plot(t, res["torque_bit"][sel] / 1e3, lw=0.8, label="on bit")
    ax[1].set_ylabel("torque [kN m]")
    ax[1].legend(loc="upper right", fontsize=8)
    ax[2].plot(t, res["wob"][sel] / 1e3, lw=0.8, label="bit-rock force")
    if "force_bottom" in data:
        ax[2].plot(t, res["force_bottom"][sel] / 1e3, lw=0.8, label="string on bit")
    ax[2].set_ylabel("weight on bit [kN]")
    ax[2].legend(loc="upper right", fontsize=8)
    ax[3].plot(t, res["rop"][sel] * 3600.0, lw=0.8)
    stuck = stuck_flags(res["mode"][sel])[0] > 0.5
    if stuck.any():
        for a in ax:
            a.fill_between(t, 0, 1, where=stuck, transform=a.get_xaxis_transform(),
                           color="r", alpha=0.12, lw=0, label="bit stuck" if a is ax[3] else None)
        ax[3].legend(loc="upper right", fontsize=8)
    ax[3].set_ylabel("ROP [m/h]")
    if motor:  # the mud motor: its pressure drop (the torque it gives) and its speed
        ax[4].plot(t, res["motor_dp"][sel] / 1e6, lw=0.8, color="C2")
        ax[4].set_ylabel("motor dp [MPa]", color="C2")
        tw = ax[4].twinx()
        tw.plot(t, res["omega_motor"][sel] * rpm, lw=0.8, color="C4")
        tw.set_ylabel("motor speed [rpm]", color="C4")
    ax[-1].set_xlabel("time [s]")
    fig.suptitle("top drive + distributed string + bit" + (f": {title}" if title else ""))
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_reflection(study: dict, path, title: str = "") -> None:
    """|R| against frequency: markers measured, lines analytic; study = {controller: dict
    with freqs [Hz], measured, analytic (complex)} (studies.string_controllers)."""
    fig, ax = plt.subplots(figsize=(8, 4.8))
    for c, d in study.items():
        col = COLORS.get(c)
        f = np.asarray(d["freqs"])
        ax.semilogx(f, np.abs(d["analytic"]), color=col, lw=1.2,
                    label=f"{c}: analytic |(Zc - Z)/(Zc + Z)|")
        ax.semilogx(f, np.abs(d["measured"]), "o", color=col, ms=4, mfc="none",
                    label=f"{c}: measured (wave sent up the string)")
    ft = study.get("softspeed", {}).get("f_t")
    if ft:
        ax.axvline(ft, color="0.5", ls="--", lw=0.8)
        ax.text(ft, 1.01, f" first mode {ft:.3f} Hz (SoftSpeed f_t)", fontsize=7, color="0.3")
    ax.set_xlabel("frequency [Hz]")
    ax.set_ylabel("|R| torque-wave reflection at the top")
    ax.set_ylim(0, 1.05)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=7, loc="lower left")
    ax.set_title(title or "reflection coefficient of the top drive")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_comparison(table: dict, path, title: str = "") -> None:
    """SSI, stick fraction, ROP [m/h] and MSE [MPa] against the set-point [rpm];
    table = {controller: [row with rpm, ssi, stick_fraction, rop, mse]}."""
    fig, ax = plt.subplots(2, 2, figsize=(10, 7), sharex=True)
    keys = [("ssi", "SSI = (max - min) / (2 mean) of bit speed", 1.0),
            ("stick_fraction", "fraction of time stuck", 1.0),
            ("rop", "ROP [m/h]", 3600.0), ("mse", "MSE [MPa]", 1e-6)]
    for a, (k, label, scale) in zip(ax.flat, keys, strict=True):
        for c, rows in table.items():
            rpm = [r["rpm"] for r in rows]
            a.plot(rpm, [r[k] * scale for r in rows], "o-", color=COLORS.get(c), ms=4,
                   label=c)
        a.set_ylabel(label)
        a.grid(True, alpha=0.3)
    for a in ax[1]:
        a.set_xlabel("surface speed set-point [rpm]")
    ax[0, 0].legend(fontsize=8)
    fig.suptitle(title or "controller comparison")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


__all__ = ["plot_string_system", "plot_reflection", "plot_comparison"]
