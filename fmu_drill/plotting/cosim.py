"""Figures of the co-simulation: bit and top-drive speeds, torques, weight on bit, ROP."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


def plot_cosim(res, path, title: str = "") -> None:
    """Four stacked panels against time [s] of a :class:`~fmu_drill.cosim.master.CosimResult`."""
    t = res.t
    fig, ax = plt.subplots(4, 1, figsize=(9, 9), sharex=True)
    ax[0].plot(t, res["drillbit.omega_bit"], lw=0.8, label="bit")
    ax[0].plot(t, res["topdrive.omega_top"], lw=0.8, label="top drive")
    ax[0].set_ylabel("angular velocity [rad/s]")
    ax[0].legend(loc="upper right")
    ax[1].plot(t, res["drillbit.torque_string"] / 1e3, lw=0.8, label="string (surface)")
    ax[1].plot(t, res["drillbit.torque_bit"] / 1e3, lw=0.8, label="on bit")
    ax[1].plot(t, res["topdrive.tau_motor"] / 1e3, lw=0.8, label="motor")
    ax[1].set_ylabel("torque [kN m]")
    ax[1].legend(loc="upper right")
    ax[2].plot(t, res["drillbit.wob"] / 1e3, lw=0.8)
    ax[2].set_ylabel("weight on bit [kN]")
    ax[3].plot(t, res["drillbit.rop"] * 3600.0, lw=0.8)
    from ..physics.coupled import stuck_flags

    stuck = (res.data["drillbit.stuck"] if "drillbit.stuck" in res.data
             else stuck_flags(res["drillbit.mode"])[0]) > 0.5
    if stuck.any():
        ax[3].fill_between(t, 0, 1, where=stuck, transform=ax[3].get_xaxis_transform(),
                           color="r", alpha=0.15, label="stuck")
        ax[3].legend(loc="upper right")
    ax[3].set_ylabel("ROP [m/h]")
    ax[3].set_xlabel("time [s]")
    fig.suptitle(f"co-simulation DrillBit + TopDrive ({res.algorithm}, h = {res.step:g} s)"
                 + (f": {title}" if title else ""))
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_records(res, path, names: list[str] | None = None, title: str = "",
                 most: int = 8) -> None:
    """Stacked panels of recorded outputs against time [s] (any system; units from the FMUs).

    names: the outputs to draw (default: the first ``most`` recorded ones).
    """
    names = list(names or res.data)[:most]
    fig, ax = plt.subplots(len(names), 1, figsize=(9, 1.6 * len(names) + 1), sharex=True,
                           squeeze=False)
    for a, name in zip(ax[:, 0], names, strict=True):
        a.plot(res.t, res.data[name], lw=0.8)
        unit = res.units.get(name, "")
        a.set_ylabel(f"{name}" + (f"\n[{unit}]" if unit else ""), fontsize=8)
    ax[-1, 0].set_xlabel("time [s]")
    if title:
        ax[0, 0].set_title(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
