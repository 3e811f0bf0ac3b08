"""The main job's stage ``well``: drilling studies on a deviated well (issue 16 items 7, 8;
docs/well.md "Studies on deviated wells").

On the J well (``well-j-2500``, in process, the wall friction in every cell):

* the trajectory and the soft-string torque and drag (figures ``well_trajectory.png``,
  ``well_torque_drag.png``);
* off bottom: steady rotation at 60 rpm (its surface torque against the soft-string rotating
  torque plus the viscous drag), and a start-up from rest at 5 rpm with the stiff PI, with the
  preset's friction_static 0.3 > friction_dynamic 0.2 and with both 0.2: torsional stick-slip
  with no bit only in the first (``well_off_bottom.png``);
* on bottom: the controller comparison (SSI, stick fraction, ROP, MSE against rpm; stiff,
  SoftSpeed, ZTorque) with the wall friction and without it (``well_controllers.png``);
* a regime map over the dynamic friction coefficient (static = 1.5 x dynamic) and rpm, stiff
  PI, on bottom (``well_regime_map.png``);
* a driller's procedure, in process: drilling at 100 rpm, the block picked up at 300 m/h (the
  string lifts the bit off the rock), held, lowered at 90 m/h to tag bottom, the weight put
  back on by the autodriller (``well_procedure.png``).
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np

from ..numerics.drilling_system import DrillingSystem, drilling_metrics
from ..physics.string import load_string_preset
from ..physics.torque_drag import tension_static, torque_drag
from ..physics.well import Well
from .string_controllers import compare_controllers

PRESET = "well-j-2500"
RPMS = (40, 60, 80, 100, 120)
MAP_MU = (0.0, 0.1, 0.2, 0.3)
MAP_RPM = (40, 60, 80, 100, 120)
KEYS = ("rpm", "ssi", "stick_fraction", "rop", "mse", "stick_slip_period")


def _friction(p, mu_s: float, mu_d: float):
    return dataclasses.replace(p, well=Well(p.well.trajectory, mu_s, mu_d))


def off_bottom_runs(p, t_end: float = 90.0) -> dict:
    """Steady off-bottom rotation at 60 rpm and start-ups from rest at 5 rpm."""
    s = DrillingSystem.from_preset(p, controller="softspeed", rpm=60.0, off_bottom=True)
    r = s.run(40.0, record_every=10)
    k = r.t.size // 2
    om = 2 * math.pi
    drag = sum(x.damping * x.material.rho * x.J * om * x.length for x in p.string.sections)
    td = torque_drag(p, mu=p.well.friction_dynamic).torque_rotating
    steady = float(np.mean(r["torque_top"][k:]))
    out = {"steady_torque": steady, "soft_string_torque": td, "viscous_drag": drag,
           "steady_rel_error": abs(steady / (td + drag) - 1.0),
           "hook_load": float(r["hook_load"][-1]), "hook_load_static": float(
               tension_static(p, 0.0)), "start_up": {}}
    runs = {}
    for name, pp in (("mu_s > mu_d", p), ("mu_s = mu_d", _friction(p, 0.2, 0.2))):
        s = DrillingSystem.from_preset(pp, controller="stiff", rpm=5.0, off_bottom=True,
                                       start="rest")
        r = s.run(t_end, record_every=10)
        m = drilling_metrics(r, s.bit_params.a)
        k = r.t.size // 2
        out["start_up"][name] = {"friction_static": pp.well.friction_static,
                                 "friction_dynamic": pp.well.friction_dynamic,
                                 "stick_fraction": m["stick_fraction"],
                                 "stick_slip_period": m["stick_slip_period"],
                                 "torque_swing": float(np.ptp(r["torque_top"][k:])),
                                 "omega_bit_min": float(np.min(r["omega_bit"][k:]))}
        runs[name] = r
    ts = torque_drag(p, mu=p.well.friction_static).torque_rotating
    out["break_off_torque"] = ts
    out["lumped_swing_estimate"] = 2 * (1 - p.well.friction_dynamic / p.well.friction_static) * ts
    return out, runs


def regime_map(p, mus=MAP_MU, rpms=MAP_RPM, t_end: float = 40.0) -> dict:
    """SSI and stick fraction over (mu_d, rpm), stiff PI, on bottom (mu_s = 1.5 mu_d)."""
    ssi = np.zeros((len(mus), len(rpms)))
    stick = np.zeros_like(ssi)
    for i, mu in enumerate(mus):
        pp = _friction(p, 1.5 * mu, mu)
        for j, rpm in enumerate(rpms):
            s = DrillingSystem.from_preset(pp, controller="stiff", rpm=float(rpm))
            m = drilling_metrics(s.run(t_end, record_every=10), s.bit_params.a)
            ssi[i, j] = m["ssi"]
            stick[i, j] = m["stick_fraction"]
    return {"mu_dynamic": list(mus), "rpm": list(rpms), "ssi": ssi.tolist(),
            "stick_fraction": stick.tolist()}


PICK_UP_AND_TAG = (("drill", 10.0, {"rpm": 100.0}), ("pick up", 6.0, {"block_speed": -300.0}),
                   ("hold", 6.0, {"block_speed": 0.0}),
                   ("lower to tag", 20.0, {"block_speed": 90.0}),
                   ("put on weight", 10.0, {"wob": 60e3}))


def pick_up_and_tag(p) -> tuple[dict, object, list, object]:
    """The procedure :data:`PICK_UP_AND_TAG` on bottom in process: (numbers, record, step
    starts, procedure). Numbers [m, N, 1]: ``lift`` the bit's height above its deepest cut
    at the end of the hold, ``held_off_bottom`` the fraction of the hold off the rock,
    ``tag_offset`` the depth where it is back on the rock minus its deepest cut,
    ``revolution_cut`` the depth drilled in a revolution before, ``min_wob`` the rock's least
    force on the bit, ``min_force_bottom`` the string's (< 0: it pulled)."""
    from ..physics.coupled import OFF_BOTTOM_MODES
    from .procedure import Procedure, Step, run_procedure

    proc = Procedure("on", tuple(Step(n, d, **kw) for n, d, kw in PICK_UP_AND_TAG))
    r, starts = run_procedure(p, proc)
    off = np.isin(r["mode"], OFF_BOTTOM_MODES)
    hold = (r.t > starts[2] + 1.0) & (r.t <= starts[3])
    deepest = float(np.max(r["depth"][r.t <= starts[3]]))
    k_land = int(np.argmax(~off & (r.t > starts[3])))
    nums = {"lift": deepest - float(r["depth"][hold][-1]),
            "held_off_bottom": float(np.mean(off[hold])),
            "tag_offset": float(r["depth"][k_land]) - deepest,
            "tag_time": float(r.t[k_land]),
            "revolution_cut": float(np.mean(r["rop"][r.t < starts[1]])) * 60.0 / 100.0,
            "min_wob": float(np.min(r["wob"])),
            "min_force_bottom": float(np.min(r["force_bottom"]))}
    return nums, r, starts, proc


def deviated_well_study(out: Path) -> dict:
    """The stage's numbers (a dict of the fields of ``WellStudyResult``) and its figures."""
    from ..plotting.string import plot_comparison, plot_string_system
    from ..plotting.well import plot_torque_drag, plot_well
    from ..plotting.well_study import plot_regime_map

    p = load_string_preset(PRESET)
    plot_well(p, out / "well_trajectory.png", title=f"{p.name}: {p.description}")
    plot_torque_drag(torque_drag(p), out / "well_torque_drag.png",
                     title=f"{p.name}: soft-string torque and drag (mu {p.well.friction_dynamic:g},"
                     " bit off bottom)")
    off, runs = off_bottom_runs(p)
    plot_string_system(runs["mu_s > mu_d"], out / "well_off_bottom.png",
                       title=f"{p.name} off bottom, stiff PI 5 rpm from rest, friction "
                       f"{p.well.friction_static:g}/{p.well.friction_dynamic:g}")
    table = compare_controllers(p, RPMS, t_end=40.0)
    flat = compare_controllers(_friction(p, 0.0, 0.0), RPMS, t_end=40.0)
    plot_comparison(table, out / "well_controllers.png",
                    title=f"{p.name} on bottom with wall friction: controllers against the "
                    "surface set-point (40 s runs, metrics over the last 20 s)")
    rmap = regime_map(p)
    plot_regime_map(rmap, out / "well_regime_map.png",
                    title=f"{p.name} on bottom, stiff PI: SSI over wall friction and speed")
    from ..plotting.procedure import plot_procedure

    proc_nums, rec, starts, proc = pick_up_and_tag(p)
    plot_procedure(rec, starts, [s.name for s in proc.steps], out / "well_procedure.png",
                   title=f"{p.name}, softspeed: drill, pick up (the bit lifts off), hold, "
                   "lower to tag, put on weight (in process)")
    pick = lambda t: {c: [{k: r[k] for k in KEYS} for r in rows] for c, rows in t.items()}  # noqa: E731
    return {"preset": p.name, "off_bottom": off, "controllers": pick(table),
            "controllers_frictionless": pick(flat), "regime_map": rmap,
            "procedure": proc_nums}


__all__ = ["deviated_well_study", "off_bottom_runs", "regime_map", "pick_up_and_tag", "PRESET",
           "PICK_UP_AND_TAG"]
