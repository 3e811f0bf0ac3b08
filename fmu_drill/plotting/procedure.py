"""The figure of a driller's procedure (studies/procedure.py): surface and bit speed, surface
torque, hook load, weight on bit and bit depth against time, the steps marked."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


def plot_procedure(res, starts, names, path, title: str = "") -> None:
    """res: a record with the columns of ``numerics.drilling_system.RECORD``; starts [s] and
    names of the steps."""
    t = np.asarray(res.t)
    rpm = 30.0 / np.pi
    fig, ax = plt.subplots(5, 1, figsize=(9, 11), sharex=True)
    ax[0].plot(t, res["omega_top"] * rpm, color="k", lw=1.0, label="surface")
    ax[0].plot(t, res["omega_bit"] * rpm, color="C0", lw=0.8, label="bit")
    ax[0].set_ylabel("speed [rpm]")
    ax[0].legend(loc="upper right", fontsize=8)
    ax[1].plot(t, res["torque_top"] / 1e3, lw=0.8, label="string at surface")
    ax[1].plot(t, res["torque_bit"] / 1e3, lw=0.8, label="on bit")
    ax[1].set_ylabel("torque [kN m]")
    ax[1].legend(loc="upper right", fontsize=8)
    hook = np.asarray(res["hook_load"], dtype=float)
    ax[2].plot(t, hook / 1e3, lw=0.8, color="C4")
    ax[2].set_ylabel("hook load [kN]")
    ax[3].plot(t, res["force_bottom"] / 1e3, lw=0.6, color="0.55",
               label="string on bit (< 0 pulling)")
    ax[3].plot(t, res["wob"] / 1e3, lw=0.8, color="C3", label="rock on bit (WOB)")
    ax[3].set_ylabel("force on bit [kN]")
    ax[3].legend(loc="upper right", fontsize=8)
    ax[4].plot(t, res["depth"], lw=0.8, color="C2", label="bit depth")
    ax[4].set_ylabel("bit depth [m]\n(from the start)")
    ax[4].invert_yaxis()  # deeper down
    if "block_velocity" in res.data:
        b = ax[4].twinx()
        b.plot(t, np.asarray(res["block_velocity"]) * 3600.0, lw=0.8, color="C1", ls="--")
        b.set_ylabel("block speed [m/h]\n(dashed, down > 0)", color="C1")
    ax[4].set_xlabel("time [s]")
    for a in ax:
        for s in starts[1:]:
            a.axvline(s, color="0.6", lw=0.6, ls="--")
        a.grid(alpha=0.3)
    top = ax[0].get_ylim()[1]
    for s, name in zip(starts, names, strict=True):
        ax[0].text(s, top, f" {name}", fontsize=7, va="top", rotation=90, color="0.3")
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


__all__ = ["plot_procedure"]
