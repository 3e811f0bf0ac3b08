"""``fmu-drill well show|torque-drag``: the well's trajectory and soft-string torque and drag
(docs/well.md)."""

from __future__ import annotations

import math

from ..errors import ParameterError, check_finite
from .common import PLOT_OUT, STRING_PRESET, Number, Outputs, print_json, print_table

MU = Number(0.0, 1.0)
WOB = Number(0.0, 1e7, unit="N")
BIT_TORQUE = Number(0.0, 1e6, unit="N m")
DX = Number(0.01, 100.0, unit="m")


def register(sub) -> None:
    w = sub.add_parser("well", help="the well: trajectory, soft-string torque and drag "
                       "(docs/well.md)")
    ws = w.add_subparsers(dest="well_command", metavar="SUBCOMMAND")

    s = ws.add_parser("show", help="the trajectory of a string preset's well",
                      description="The trajectory of a string preset's [well] (minimum "
                      "curvature between the survey stations): TVD, horizontal displacement, "
                      "dogleg severity, the string's sections along it. SI units, angles in "
                      "degrees.")
    s.add_argument("--preset", type=STRING_PRESET, required=True,
                   help="string preset: a name of `fmu-drill presets` or a path to a .toml")
    s.add_argument("--json", action="store_true", help="print one JSON object")
    s.add_argument("--plot", type=PLOT_OUT, default=None,
                   help="vertical section, plan view and DLS (.png, .pdf or .svg)")
    s.set_defaults(func=run_show)

    t = ws.add_parser("torque-drag", help="soft-string torque and drag of a string preset",
                      description="Soft-string torque and drag (Johancsik et al. 1984; "
                      "MODEL.md section 9) of the preset's string in its well: hook loads "
                      "static, pick-up, slack-off and rotating [N], the surface torque when "
                      "rotating [N m]; bit off bottom unless --wob is given.")
    t.add_argument("--preset", type=STRING_PRESET, required=True,
                   help="string preset: a name of `fmu-drill presets` or a path to a .toml")
    t.add_argument("--mu", type=MU, default=None,
                   help="friction coefficient in [0, 1] for both directions (default: the "
                   "preset's friction_dynamic; the break-off torque uses friction_static "
                   "unless --mu is given)")
    t.add_argument("--wob", type=WOB, default=0.0,
                   help="weight on bit in [0, 1e7] N (default 0: off bottom)")
    t.add_argument("--bit-torque", dest="bit_torque", type=BIT_TORQUE, default=0.0,
                   help="torque on bit in [0, 1e6] N m (default 0)")
    t.add_argument("--dx", type=DX, default=1.0,
                   help="largest cell of the integration in [0.01, 100] m (default 1)")
    t.add_argument("--json", action="store_true", help="print one JSON object")
    t.add_argument("--plot", type=PLOT_OUT, default=None,
                   help="tension, torque and normal force against md (.png, .pdf or .svg)")
    t.set_defaults(func=run_torque_drag)
    w.set_defaults(func=lambda args: (w.print_help(), 0)[1])


def well_summary(preset) -> dict:
    """Stations, TVD at TD, horizontal displacement, max DLS and the pieces of the string
    with their md ranges (the JSON of ``well show``)."""
    from ..physics.torque_drag import pipe_of

    traj, pipe = preset.well.trajectory, pipe_of(preset)
    end = traj.at(preset.length)
    last = traj.at(traj.length)
    return {"preset": preset.name, "length": preset.length, "survey_length": traj.length,
            "stations": [[float(m), float(i), float(a)] for m, i, a in traj.stations],
            "tvd_at_td": float(end.tvd), "north_at_td": float(end.north),
            "east_at_td": float(end.east),
            "horizontal_displacement": float(math.hypot(end.north, end.east)),
            "tvd_at_survey_end": float(last.tvd),
            "max_dls": float(traj.dls_stations.max()), "dls_unit": "deg/30 m",
            "dls": [float(x) for x in traj.dls_stations],
            "friction_static": preset.well.friction_static,
            "friction_dynamic": preset.well.friction_dynamic,
            "stribeck_speed": preset.well.stribeck_speed,
            "sections": [{"name": n, "md_top": float(a), "md_bottom": float(b),
                          "buoyed_weight_per_length": float(w), "outer_radius": float(r)}
                         for n, a, b, w, r in zip(pipe.names, pipe.top, pipe.bottom,
                                                  pipe.weight, pipe.radius, strict=True)]}


def run_show(args) -> int:
    from ..physics.string import load_string_preset

    preset = load_string_preset(args.preset)
    out = well_summary(preset)
    with Outputs() as o:
        if args.plot:
            from ..plotting.well import plot_well

            plot_well(preset, o.path(args.plot), title=f"{preset.name}: {preset.length:.0f} m")
            out["plot"] = args.plot
    if args.json:
        print_json(out)
    else:
        print_table({k: v for k, v in out.items() if k not in ("stations", "sections", "dls")})
        for s in out["sections"]:
            print(f"  {s['name']}: md {s['md_top']:.1f} - {s['md_bottom']:.1f} m")
    return 0


def run_torque_drag(args) -> int:
    from ..physics.string import load_string_preset
    from ..physics.torque_drag import torque_drag

    mu = None if args.mu is None else check_finite("mu", args.mu)
    if mu is not None and not 0.0 <= mu <= 1.0:
        raise ParameterError("mu", mu, "in [0, 1]")
    wob, tb, dx = (check_finite(n, v) for n, v in (("wob", args.wob),
                                                    ("bit-torque", args.bit_torque),
                                                    ("dx", args.dx)))
    if not 0.0 <= wob <= 1e7:
        raise ParameterError("wob", wob, "in [0, 1e7] N")
    if not 0.0 <= tb <= 1e6:
        raise ParameterError("bit-torque", tb, "in [0, 1e6] N m")
    if not 0.01 <= dx <= 100.0:
        raise ParameterError("dx", dx, "in [0.01, 100] m")
    preset = load_string_preset(args.preset)
    r = torque_drag(preset, mu=mu, wob=wob, bit_torque=tb, dx=dx, mu_static=mu)
    out = {"preset": preset.name, "mu": r.mu,
           "mu_static": preset.well.friction_static if mu is None else mu,
           "wob": wob, "bit_torque": tb, "dx": dx, "on_bottom": wob > 0.0,
           "hook_load_static": r.hook_load_static, "hook_load_pickup": r.hook_load_pickup,
           "hook_load_slackoff": r.hook_load_slackoff,
           "hook_load_rotating": r.hook_load_rotating, "torque_rotating": r.torque_rotating,
           "torque_breakoff": r.profiles["breakoff"].surface_torque,
           "units": {"hook_load": "N", "torque": "N m", "md": "m", "tension": "N",
                     "normal_force": "N/m"}}
    with Outputs() as o:
        if args.plot:
            from ..plotting.well import plot_torque_drag

            plot_torque_drag(r, o.path(args.plot), title=f"{preset.name}: soft-string torque "
                             f"and drag (mu {r.mu:g}, wob {wob / 1e3:g} kN)")
            out["plot"] = args.plot
    if args.json:
        out["profiles"] = {m: {"md": p.md.tolist(), "tension": p.tension.tolist(),
                               "torque": p.torque.tolist(),
                               "normal_force": p.normal_force.tolist()}
                           for m, p in r.profiles.items()}
        print_json(out)
    else:
        print_table({k: v for k, v in out.items() if k != "units"})
    return 0
