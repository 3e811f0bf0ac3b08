"""Figure of the mud motor between the string and the bit (docs/motor.md).

:func:`plot_motor_isolation`: the same drilling system without and with the motor, side by
side: the top-drive, string-bottom and bit speeds [rpm] and the surface torque [kN m] against
time (records with the columns of ``numerics.drilling_system.RECORD``).
"""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


def plot_motor_isolation(bare, motor, path, title: str = "",
                         window: tuple[float, float] | None = None) -> None:
    """bare, motor: records of the system without and with its motor; window (t0, t1) [s]."""
    fig, ax = plt.subplots(2, 2, figsize=(11, 6.5), sharex=True, sharey="row")
    rpm = 30.0 / np.pi
    for j, (res, name) in enumerate(((bare, "without the motor"), (motor, "with the motor"))):
        t = np.asarray(res.t)
        sel = np.ones(t.size, bool) if window is None else (t >= window[0]) & (t <= window[1])
        t = t[sel]
        a = ax[0, j]
        a.plot(t, res["omega_top"][sel] * rpm, color="k", lw=1.0, label="top drive")
        a.plot(t, res["omega_string_bottom"][sel] * rpm, color="C1", lw=0.8,
               label="string bottom (stator)")
        a.plot(t, res["omega_bit"][sel] * rpm, color="C0", lw=0.8, label="bit")
        w = res["omega_bit"][sel]
        a.set_title(f"{name}: SSI at the bit {np.ptp(w) / (2 * np.mean(w)):.3g}")
        a.grid(alpha=0.3)
        ax[1, j].plot(t, res["torque_top"][sel] / 1e3, color="C3", lw=0.8)
        ax[1, j].grid(alpha=0.3)
        ax[1, j].set_xlabel("time [s]")
    ax[0, 0].set_ylabel("speed [rpm]")
    ax[1, 0].set_ylabel("surface torque [kN m]")
    ax[0, 1].legend(loc="upper right", fontsize=8)
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


__all__ = ["plot_motor_isolation"]
