"""``fmu-drill stability``: linear stability of steady drilling (docs/stability.md)."""

from __future__ import annotations

import numpy as np

from .common import PLOT_OUT, STRING_PRESET, Number, Outputs, print_json, print_table

FMAX = Number(0.0, 1000.0, lo_open=True, unit="Hz")
RE_MIN = Number(-50.0, 0.0, hi_open=True, unit="1/s")


def register(sub) -> None:
    s = sub.add_parser(
        "stability", help="linear stability of steady drilling: certified characteristic "
        "roots (docs/stability.md)",
        description="Linearizes steady drilling of the in-process system of a string preset "
        "(the string's sections as exact transfer matrices with their damping, the bit's "
        "RGD cutting stiffness with the delay t_N = 2 pi/(n Omega), the bit's mass and "
        "inertia, the hook and the top drive's impedance) and prints the rightmost roots of "
        "its characteristic function up to --fmax (Newton to a step < 1e-10 1/s) and the "
        "number with Re s > 0 certified by the argument principle. SI units.")
    s.add_argument("--preset", type=STRING_PRESET, default="well-3km",
                   help="string preset (default well-3km)")
    s.add_argument("--family", choices=("axial", "torsional", "coupled"), default="coupled",
                   help="the loop: axial (rotation prescribed), torsional (axial motion held "
                   "at the rate of penetration) or coupled (default)")
    s.add_argument("--rotation", choices=("prescribed", "dynamic"), default=None,
                   help="prescribed: Omega fixed, so t_N fixed (the axial loop alone: family "
                   "axial); dynamic: the rotation follows (families torsional and coupled); "
                   "default: the family's")
    s.add_argument("--hook", choices=("load", "velocity"), default="load",
                   help="axial top: the hook load held (default, as the simulator) or the "
                   "hook velocity held")
    s.add_argument("--controller", choices=("stiff", "softspeed", "ztorque"),
                   default="softspeed", help="top-drive controller (default softspeed)")
    s.add_argument("--rpm", type=Number(1.0, 400.0, unit="rpm"), default=None,
                   help="surface speed in [1, 400] rpm (default: the preset's)")
    s.add_argument("--wob", type=Number(0.0, 1e7, lo_open=True, unit="N"), default=None,
                   help="weight on bit in (0, 1e7] N (default: the preset's); it must exceed "
                   "the bit's contact force n a l sigma")
    s.add_argument("--fmax", type=FMAX, default=20.0,
                   help="frequency limit of the roots and of the count in (0, 1000] Hz "
                   "(default 20)")
    s.add_argument("--re-min", dest="re_min", type=RE_MIN, default=-2.0,
                   help="leftmost real part of the roots listed in [-50, 0) 1/s "
                   "(default -2)")
    s.add_argument("--roots", type=Number(1, 1000, integer=True), default=20,
                   help="how many roots to list, integer in [1, 1000] (default 20)")
    s.add_argument("--json", action="store_true", help="print one JSON object")
    s.add_argument("--plot", type=PLOT_OUT, default=None,
                   help="the roots in the complex plane (.png, .pdf or .svg)")
    s.add_argument("--nyquist", type=PLOT_OUT, default=None,
                   help="Nyquist diagrams of the axial and the torsional loop up to --fmax "
                   "(.png, .pdf or .svg); their margins are in the output either way")
    s.set_defaults(func=run)
    register_map(sub)


def run(args) -> int:
    from ..numerics.stability import linear_from_preset
    from ..physics.string import as_preset

    preset = as_preset(args.preset)
    lin = linear_from_preset(preset, args.controller, args.rpm, args.wob, args.family,
                             args.rotation, args.hook)
    rs = lin.roots(args.fmax, args.re_min)
    rotation = "prescribed" if lin.family == "axial" else "dynamic"
    out = {"preset": preset.name, "family": lin.family, "rotation": rotation,
           "hook": args.hook, "controller": args.controller, "steady": lin.steady,
           **rs.to_dict(args.roots)}
    from ..numerics.stability_loops import loop_gains

    loops = loop_gains(lin, args.fmax)
    out["margins"] = {k: v["margins"] for k, v in loops.items()}
    with Outputs() as o:
        if args.nyquist:
            from ..plotting.stability import plot_nyquist

            plot_nyquist(loops, o.path(args.nyquist), title=f"{preset.name}, "
                         f"{args.controller}, {lin.steady['rpm']:.0f} rpm, "
                         f"{lin.steady['wob'] / 1e3:.1f} kN")
            out["nyquist"] = args.nyquist
        if args.plot:
            from ..plotting.stability import plot_roots

            plot_roots({**out, **rs.to_dict(rs.roots.size)}, o.path(args.plot),
                       title=f"{preset.name}, {lin.family}, {args.controller}, "
                       f"{lin.steady['rpm']:.0f} rpm, {lin.steady['wob'] / 1e3:.1f} kN")
            out["plot"] = args.plot
    if args.json:
        print_json(out)
        return 0
    r = out["rightmost"]
    print_table({"preset": out["preset"], "family": out["family"], "hook": out["hook"],
                 "controller": out["controller"], "rpm": lin.steady["rpm"],
                 "wob [N]": lin.steady["wob"], "rop [m/h]": lin.steady["rop_m_per_h"],
                 "unstable_count": out["unstable_count"], "certified": out["certified"],
                 "reason": out["reason"], "fmax [Hz]": out["fmax_hz"],
                 "rightmost Re [1/s]": r["re"] if r else None,
                 "rightmost f [Hz]": r["freq_hz"] if r else None,
                 "axial gain margin": out["margins"]["axial"]["gain_margin"],
                 "torsional gain margin": out["margins"]["torsional"]["gain_margin"]})
    for row in out["roots"]:
        print(f"  Re {row['re']:+.6f} 1/s   f {row['freq_hz']:.6f} Hz")
    return 0


def register_map(sub) -> None:
    from .sweep import ADDRESS, GRID

    m = sub.add_parser(
        "stability-map", help="stability map of steady drilling over two parameters "
        "(docs/stability.md)",
        description="The rightmost characteristic root and the certified number of roots "
        "with Re s > 0 (fmu-drill stability) at every point of a grid of two parameters "
        "(rpm, wob, damping, axial_damping, pipe_length, the bit's SI fields, the top "
        "drive's fields), on a local pool or a dask scheduler; with --simulate T the "
        "in-process system's regime at each point beside it. SI units.")
    m.add_argument("--preset", type=STRING_PRESET, default="well-3km",
                   help="string preset (default well-3km)")
    m.add_argument("--x", type=GRID, default="rpm=40:160:9",
                   help="horizontal parameter NAME=START:STOP:N (default rpm=40:160:9)")
    m.add_argument("--y", type=GRID, default="wob=35000:80000:9",
                   help="vertical parameter NAME=START:STOP:N (default wob=35000:80000:9)")
    m.add_argument("--family", choices=("axial", "torsional", "coupled"), default="coupled",
                   help="the loop (default coupled)")
    m.add_argument("--hook", choices=("load", "velocity"), default="load",
                   help="axial top (default load)")
    m.add_argument("--controller", choices=("stiff", "softspeed", "ztorque"),
                   default="softspeed", help="top-drive controller (default softspeed)")
    m.add_argument("--fmax", type=FMAX, default=10.0,
                   help="frequency limit in (0, 1000] Hz (default 10)")
    m.add_argument("--simulate", type=Number(0.0, 600.0, unit="s"), default=0.0,
                   help="also simulate every point for this long in [0, 600] s and map its "
                   "regime (default 0: no)")
    m.add_argument("--workers", type=Number(1, 64, integer=True), default=1,
                   help="local worker processes, integer in [1, 64] (default 1)")
    m.add_argument("--scheduler", type=ADDRESS, default=None,
                   help="a dask scheduler address tcp://HOST:PORT instead of local workers")
    m.add_argument("--json", action="store_true", help="print one JSON object")
    m.add_argument("--plot", type=PLOT_OUT, default=None,
                   help="the map (.png, .pdf or .svg)")
    m.set_defaults(func=run_map)


def run_map(args) -> int:
    from ..errors import ParameterError
    from ..physics.string import as_preset
    from ..studies.stability_map import MAP_PARAMS, MapSpec, map_summary, stability_map
    from ..studies.sweep_points import parse_grid

    axes = []
    for opt, text in (("--x", args.x), ("--y", args.y)):
        try:
            ax = parse_grid(text)
        except ParameterError as exc:
            raise ParameterError(opt, text, exc.allowed) from None
        if ax.name not in MAP_PARAMS:
            raise ParameterError(opt, text, "NAME=... with NAME one of " + ", ".join(
                MAP_PARAMS))
        if len(ax.values) > 200 or not all(isinstance(v, int | float) for v in ax.values):
            raise ParameterError(opt, text, "NAME=START:STOP:N with N <= 200 numbers")
        if axes and ax.name == axes[0].name:
            raise ParameterError(opt, text, f"another parameter than --x ({ax.name})")
        axes.append(ax)
    preset = as_preset(args.preset)
    spec = MapSpec(preset, axes[0].name, axes[0].values, axes[1].name, axes[1].values,
                   args.controller, args.family, None, args.hook, args.fmax,
                   simulate=args.simulate)
    m = stability_map(spec, workers=args.workers, scheduler=args.scheduler)
    out = {"preset": preset.name, "controller": args.controller, "family": args.family,
           "fmax_hz": args.fmax, **map_summary(m)}
    with Outputs() as o:
        if args.plot:
            from ..plotting.stability import plot_stability_map

            plot_stability_map(m["xs"], m["ys"], m["rmax"], m["count"], o.path(args.plot),
                               spec.x, spec.y, title=f"{preset.name}, {args.controller}, "
                               f"{args.family}, roots below {args.fmax:g} Hz",
                               regime=m["regime"] if args.simulate > 0 else None)
            out["plot"] = args.plot
    if args.json:
        print_json(out)
        return 0
    print_table({"preset": preset.name, "points": m["points"],
                 "unstable points": out["unstable_points"],
                 "not certified": out["uncertified"], "wall time [s]": m["wall_time"],
                 "largest Re [1/s]": float(np.nanmax(m["rmax"])),
                 "smallest Re [1/s]": float(np.nanmin(m["rmax"]))})
    return 0
