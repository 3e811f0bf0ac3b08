"""Figures of the well (docs/well.md).

* :func:`plot_well`: vertical section and plan view of the trajectory with the string's
  sections drawn along the path in their own colours, and the dogleg severity against md;
* :func:`plot_torque_drag`: tension (static, pick-up, slack-off), torque (rotating, break-off)
  and the wall's normal force against md, depth down.
"""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


def section_azimuth(trajectory) -> float:
    """The azimuth [rad] of the vertical section: the closure direction at TD (0 when the
    well ends below its top)."""
    end = trajectory.at(trajectory.length)
    if np.hypot(end.north, end.east) < 1e-6:
        return 0.0
    return float(np.arctan2(end.east, end.north))


def plot_well(preset, path, title: str = "") -> None:
    """The trajectory of ``preset.well`` with the pipe's pieces (``torque_drag.pipe_of``)
    along it: vertical section (horizontal displacement along the closure azimuth against
    TVD), plan view (east against north) and DLS [deg/30 m] against md."""
    from ..physics.torque_drag import pipe_of

    traj, pipe = preset.well.trajectory, pipe_of(preset)
    az = section_azimuth(traj)
    fig, ax = plt.subplots(1, 3, figsize=(13, 5.2), gridspec_kw={"width_ratios": [1.1, 1, 0.8]})
    md = np.linspace(0.0, traj.length, 2001)
    full = traj.at(md)
    vs = full.north * np.cos(az) + full.east * np.sin(az)
    ax[0].plot(vs, full.tvd, color="0.75", lw=6, solid_capstyle="round", label="hole")
    ax[1].plot(full.east, full.north, color="0.75", lw=6, solid_capstyle="round")
    for j, name in enumerate(pipe.names):
        m = np.linspace(pipe.top[j], pipe.bottom[j], 400)
        p = traj.at(m)
        v = p.north * np.cos(az) + p.east * np.sin(az)
        label = f"{name} ({pipe.top[j]:.0f}-{pipe.bottom[j]:.0f} m)"
        ax[0].plot(v, p.tvd, color=f"C{j}", lw=2.2, label=label)
        ax[1].plot(p.east, p.north, color=f"C{j}", lw=2.2)
    st = traj.at(traj.md)
    ax[0].plot(st.north * np.cos(az) + st.east * np.sin(az), st.tvd, "k.", ms=5,
               label="survey stations")
    ax[1].plot(st.east, st.north, "k.", ms=5)
    ax[0].invert_yaxis()
    ax[0].set_xlabel(f"vertical section at azimuth {np.degrees(az) % 360:.0f} deg [m]")
    ax[0].set_ylabel("TVD [m]")
    ax[0].set_aspect("equal", adjustable="datalim")
    ax[0].legend(loc="upper right", fontsize=7)
    ax[1].set_xlabel("east [m]")
    ax[1].set_ylabel("north [m]")
    ax[1].set_aspect("equal", adjustable="datalim")
    ax[1].set_title("plan view", fontsize=10)
    ax[0].set_title("vertical section", fontsize=10)
    edges = np.repeat(traj.md, 2)[1:-1]
    ax[2].plot(np.repeat(traj.dls_stations, 2), edges, color="k", lw=1.2)
    ax[2].invert_yaxis()
    ax[2].set_xlabel("DLS [deg/30 m]")
    ax[2].set_ylabel("MD [m]")
    ax[2].set_xlim(left=0.0, right=max(1.0, 1.15 * float(traj.dls_stations.max())))
    ax[2].set_title("dogleg severity", fontsize=10)
    for a in ax:
        a.grid(alpha=0.3)
    fig.suptitle(title or preset.name)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_torque_drag(result, path, title: str = "") -> None:
    """Profiles of a :class:`~fmu_drill.physics.torque_drag.TorqueDrag` against md (down):
    tension [kN] of the static, pick-up and slack-off modes, torque [kN m] rotating (mu) and
    at break-off (mu_static), normal force [N/m] (static and pick-up)."""
    pr = result.profiles
    fig, ax = plt.subplots(1, 3, figsize=(12, 6), sharey=True)
    for mode, color in (("static", "k"), ("pickup", "C3"), ("slackoff", "C0")):
        p = pr[mode]
        ax[0].plot(p.tension / 1e3, p.md, color=color, lw=1.2,
                   label=f"{mode}: hook {p.hook_load / 1e3:.1f} kN")
    ax[0].axvline(0.0, color="0.6", lw=0.8)
    ax[0].set_xlabel("tension [kN]")
    ax[0].set_ylabel("MD [m]")
    ax[0].legend(loc="lower right", fontsize=8)
    for mode, color, what in (("rotating", "C2", f"mu {result.mu:g}"),
                              ("breakoff", "C1", "break-off, mu_static")):
        p = pr[mode]
        ax[1].plot(p.torque / 1e3, p.md, color=color, lw=1.2,
                   label=f"{what}: {p.surface_torque / 1e3:.2f} kN m")
    ax[1].set_xlabel("torque [kN m]")
    ax[1].legend(loc="lower right", fontsize=8)
    for mode, color in (("static", "k"), ("pickup", "C3"), ("slackoff", "C0")):
        p = pr[mode]
        ax[2].plot(p.normal_force, p.md, color=color, lw=1.0, label=mode)
    ax[2].set_xlabel("normal force [N/m]")
    ax[2].legend(loc="upper right", fontsize=8)
    ax[0].invert_yaxis()
    for a in ax:
        a.grid(alpha=0.3)
    fig.suptitle(title or f"soft-string torque and drag (wob {result.wob / 1e3:g} kN, bit "
                 f"torque {result.bit_torque / 1e3:g} kN m)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
