"""``fmu-drill string modes|run``: the distributed drill string (docs/string.md)."""

from __future__ import annotations

import argparse
import math

from ..errors import ParameterError, check_finite, check_int
from ..ranges import MOTOR, STRING
from .common import (
    PLOT_OUT,
    STRING_PRESET,
    InFile,
    Number,
    Outputs,
    Text,
    print_json,
    print_table,
    time_grid,
)
from .keep import add_keep_options, check_kept


def register(sub) -> None:
    s = sub.add_parser("string", help="the distributed drill string: natural frequencies, "
                       "in-process drilling system (docs/string.md)")
    ss = s.add_subparsers(dest="string_command", metavar="SUBCOMMAND")

    m = ss.add_parser("modes", help="natural frequencies of the discretised string",
                      description="Natural frequencies of the discretised string, torsional "
                      "or axial (eigenvalues of its one-step map at CFL 1) beside the "
                      "continuum's exact ones (uniform sections: closed forms / transfer "
                      "matrix). SI units.")
    m.add_argument("--family", choices=("torsional", "axial"), default="torsional",
                   help="wave family: torsional (G, J; default) or axial (E, A)")
    m.add_argument("--preset", type=STRING_PRESET,
                   help="string preset (models/presets/strings; see "
                   "`fmu-drill presets`)")
    m.add_argument("--length", type=Number(0.0, 2e4, lo_open=True, unit="m"),
                   help="uniform string length in (0, 20000] m")
    m.add_argument("--od", type=Number.of(STRING["od"]), default=0.127,
                   help="outer diameter in (0.001, 2] m (default 0.127, 5 in pipe)")
    m.add_argument("--id", dest="id_", type=Number.of(STRING["id"]),
                   default=0.1086,
                   help="inner diameter in [0, od) m (default 0.1086)")
    m.add_argument("--damping", type=Number.of(STRING["damping"]), default=0.0,
                   help="distributed damping k_t (axial: k_a) in [0, 1000] 1/s (default 0: "
                   "natural frequencies; > 0 gives damped frequencies)")
    m.add_argument("--end-inertia", dest="end_inertia", type=Number.of(STRING["end_inertia"]),
                   default=None,
                   help="inertia J_B in [0, 1e7] kg m^2 lumped at the bottom (axial: a mass "
                   "M_B in kg; default 0, or for torsion the preset's)")
    m.add_argument("--top", choices=("clamped", "free"), default="clamped",
                   help="top boundary: clamped (the top drive holds the speed) or free")
    m.add_argument("--cells", type=Number(1, 20000, integer=True), default=200,
                   help="cells over the string, integer in [1, 20000] (default 200)")
    m.add_argument("--count", type=Number(1, 100, integer=True), default=5,
                   help="number of frequencies, integer in [1, 100] (default 5)")
    m.add_argument("--json", action="store_true", help="print one JSON object")
    m.set_defaults(func=run_modes)

    r = ss.add_parser("run", help="in-process drilling system: top drive + string + bit",
                      description="Top drive + distributed string + bit-rock model in one "
                      "process at a fixed communication step; metrics (MODEL.md section 7) "
                      "over the second half.")
    r.add_argument("--preset", type=STRING_PRESET, default="well-3km",
                   help="string preset (default well-3km)")
    r.add_argument("--controller", choices=("stiff", "softspeed", "ztorque"),
                   default="softspeed", help="top-drive controller (default softspeed)")
    r.add_argument("--rpm", type=Number(1.0, 400.0, unit="rpm"), default=None,
                   help="surface speed set-point in [1, 400] rpm (default: the preset's)")
    r.add_argument("--wob", type=Number(0.0, 1e7, lo_open=True, unit="N"), default=None,
                   help="weight on bit [N] (default: "
                   "the preset's)")
    r.add_argument("--t-end", dest="t_end", type=Number(0.0, 1e5, lo_open=True, unit="s"),
                   default=60.0,
                   help="simulated time in (0, 1e5] s (default 60)")
    r.add_argument("--step", type=Number(1e-5, 0.01, unit="s"), default=1e-3,
                   help="communication step in [1e-5, 0.01] s (default 1e-3)")
    r.add_argument("--off-bottom", dest="off_bottom", action="store_true",
                   help="the bit off bottom: no bit-rock contact, the hook holds the string "
                   "(it hangs at rest axially), the lumped BHA is the string's end inertia; "
                   "with a deviated preset the wall friction alone loads the string")
    r.add_argument("--start", choices=("steady", "rest"), default="steady",
                   help="initial state: steady (drilling, or off bottom rotating at the "
                   "set-point; default) or rest (nothing turns: a start-up)")
    r.add_argument("--plot", type=PLOT_OUT,
                   help="write a figure of surface speed and torque, bit speed, weight on "
                   "bit and hook load against time (.png, .pdf or .svg)")
    r.add_argument("--autodriller", type=AutodrillerSetting(), default=None,
                   metavar="MODE=VALUE",
                   help="release the block to hold a set-point (the hook velocity then "
                   "follows the autodriller): wob=N (weight on bit in (0, 1e7] N) or rop=M "
                   "(rate of penetration in (0, 360] m/h); on bottom only")
    r.add_argument("--procedure", type=InFile(".toml"), default=None, metavar="FILE",
                   help="run a driller's procedure: a .toml of [[step]] tables (duration "
                   "[s], rpm ramped over the step, wob [N] or rop [m/h] on bottom, wob_max) "
                   "and [procedure] bottom = 'off' or 'on' (docs/string.md, 'Procedures'); "
                   "--rpm, --wob, --t-end, --off-bottom, --start and --autodriller come "
                   "from the file then")
    r.add_argument("--wob-max", dest="wob_max", type=Number(0.0, 1e7, lo_open=True, unit="N"),
                   default=None,
                   help="the autodriller's weight limit in rop mode, in (0, 1e7] N "
                   "(default none)")
    add_motor_options(r)
    add_keep_options(r, 100.0, "s", "communication point")
    r.add_argument("--json", action="store_true", help="print one JSON object")
    r.set_defaults(func=run_run)
    s.set_defaults(func=lambda args: (s.print_help(), 0)[1])


class AutodrillerSetting(Text):
    """argparse type of ``--autodriller MODE=VALUE``: wob=N in (0, 1e7] or rop=M/H in
    (0, 360]; refused in one line otherwise (a :class:`.common.Text`: its ``bad`` examples
    are the bad-input table's)."""

    def __init__(self):
        super().__init__(r"(wob|rop)=\S+", "wob=N with N in (0, 1e7] (newtons) or rop=M with "
                         "M in (0, 360] (m/h)", ("", "wob", "rop=0", "rop=400", "wob=-1",
                                                 "wob=abc", "torque=5", "wob=nan", "rop=inf"))

    def __call__(self, text: str):
        mode, _, value = super().__call__(text).partition("=")
        hi = {"wob": 1e7, "rop": 360.0}[mode]
        try:
            v = float(value)
        except ValueError:
            v = math.nan
        if not math.isfinite(v) or not 0.0 < v <= hi:
            raise argparse.ArgumentTypeError(f"{text!r} is not allowed; allowed: "
                                             f"{self.allowed}")
        return mode, v


def _string_from_args(args):
    from ..physics.string import load_string_preset, uniform_string

    if args.preset:
        if args.length is not None:
            raise ParameterError("length", args.length, "not given with --preset")
        return load_string_preset(args.preset).string
    if args.length is None:
        raise ParameterError("length", None, "given (in (0, 20000] m) when --preset is not")
    length = check_finite("length", args.length)
    if not 0.0 < length <= 2e4:
        raise ParameterError("length", length, "in (0, 20000] m")
    return uniform_string(length, check_finite("od", args.od), check_finite("id", args.id_))


def run_modes(args) -> int:
    from dataclasses import replace

    from ..numerics.string_kernel import StringModel, modes
    from ..physics.string import FAMILIES, continuum_frequencies, uniform_frequencies

    cells = check_int("cells", args.cells, 1, 20000)
    count = check_int("count", args.count, 1, 100)
    string = _string_from_args(args)
    damping = check_finite("damping", args.damping)
    if not 0.0 <= damping <= 1e3:
        raise ParameterError("damping", damping, "in [0, 1000] 1/s")
    family = args.family
    if family not in FAMILIES:
        raise ParameterError("family", family, "torsional or axial")
    key = "damping" if family == "torsional" else "axial_damping"
    secs = tuple(replace(s, **{key: damping}) for s in string.sections)
    # the preset's end inertia is torsional (kg m^2); axially the end mass is given or 0
    jb = (string.end_inertia if family == "torsional" else 0.0) if args.end_inertia is None \
        else args.end_inertia
    string = string.with_(sections=secs, end_inertia=check_finite("end-inertia", jb))
    lines = string.lines(family)
    travel = sum(ln.travel_time for ln in lines)
    model = StringModel(string, dt=travel / cells, kind=family,
                        top="velocity" if args.top == "clamped" else "torque")
    f = modes(model, count)
    if len(f) < count:  # a chain of N cells has N modes at most: say so, not a shorter list
        raise ParameterError("--count", count, f"<= {len(f)} for --cells {cells} (the "
                             f"discretized string of {model.cells} cells has {len(f)} modes; "
                             f"one per cell: give --cells >= {count} "
                             f"for {count})")
    top = lines[0]
    if len(lines) == 1:
        cont = uniform_frequencies(top.c, top.length, top.inertia, string.end_inertia,
                                   count, args.top)
        method = "uniform closed form"
    else:
        cont = continuum_frequencies(string, count, args.top, kind=family)
        method = "transfer matrix of the uniform sections"
    units = {"torsional": ("N m s/rad", "kg m^2"), "axial": ("N s/m", "kg")}[family]
    out = {"family": family, "frequencies_hz": [float(x) for x in f],
           "continuum_hz": [float(x) for x in cont] if damping == 0.0 else None,
           "continuum_method": method if damping == 0.0 else "none with damping",
           "cells": model.cells, "dt": model.dt, "wave_speed": top.c, "impedance": top.Z,
           "impedance_unit": units[0], "end_inertia_unit": units[1],
           "top": args.top, "end_inertia": string.end_inertia, "damping": damping,
           "length": string.length, "travel_time": travel,
           "sections": [{"name": s.name, "length": s.length, "od": s.od, "id": s.id,
                         "cells": int(n), "wave_speed": ln.c, "impedance": ln.Z}
                        for s, ln, n in zip([s for s in string.sections if s.length > 0],
                                            lines, model.cells_per_section, strict=True)]}
    if args.json:
        print_json(out)
    else:
        print_table({k: v for k, v in out.items() if k != "sections"})
    return 0


def add_motor_options(p) -> None:
    """--flow and --no-motor: the mud motor of a preset's [motor] table (docs/motor.md)."""
    p.add_argument("--flow", type=Number.of(MOTOR["flow_rate"]), default=None, metavar="Q",
                   help="the mud motor's flow rate in [0, 10] m3/s (default: the preset's "
                   "[motor] flow_rate; only with a preset that has a motor)")
    p.add_argument("--no-motor", dest="no_motor", action="store_true", default=None,
                   help="run the preset without its [motor] (the bit on the string's bottom)")


def motor_of(args, preset, wob: float | None):
    """The motor the run uses: the preset's [motor] with ``--flow``, None without one or with
    ``--no-motor``; refused (one line) with options it cannot run with; a one-line warning
    on stderr when its stall torque is below the bit's steady torque (with ``--autodriller
    wob=N``: at the weight it holds; the run goes on, the motor stalls)."""
    import sys

    from ..numerics.drilling_system import preset_system
    from ..physics.mud_motor import stall_warning

    flow = getattr(args, "flow", None)
    if preset.motor is None or getattr(args, "no_motor", None):
        if flow is not None:
            raise ParameterError("--flow", flow, "given only with a string preset that has a "
                                 "[motor] table (e.g. well-3km-motor), without --no-motor")
        return None
    for name in ("off_bottom", "procedure"):
        if getattr(args, name, None):
            raise ParameterError(f"--{name.replace('_', '-')}", getattr(args, name), "not "
                                 f"given with the motor of preset {preset.name} (--no-motor "
                                 "runs it without)")
    if getattr(args, "start", None) not in (None, "steady"):
        raise ParameterError("--start", args.start, f"steady with the motor of preset "
                             f"{preset.name} (--no-motor runs it without)")
    motor = preset.motor if flow is None else preset.motor.with_(flow_rate=flow)
    ad = getattr(args, "autodriller", None)
    try:  # the bit's torque at the weight the autodriller will hold, else at the preset's
        bit = preset_system(preset, wob=ad[1] if ad and ad[0] == "wob" else wob)[2]
    except ParameterError:
        if not (ad and ad[0] == "wob"):
            raise
        bit = preset_system(preset, wob=wob)[2]  # (a weight the bit refuses: the run says so)
    msg = stall_warning(motor, bit.T0)
    if msg:
        print(f"fmu-drill: {msg}", file=sys.stderr)
    return motor


def run_run(args) -> int:
    from ..numerics.drilling_system import (
        DrillingSystem,
        drilling_metrics,
        first_mode_hz,
        motor_metrics,
        run_window,
    )
    from ..physics.string import load_string_preset

    if args.procedure is not None:
        motor_of(args, load_string_preset(args.preset), None)  # (refused with a motor)
        return run_procedure_cli(args)
    t_end, step, _ = time_grid(args.t_end, args.step, 1e-5, 0.01)
    if args.rpm is not None and not 1.0 <= check_finite("rpm", args.rpm) <= 400.0:
        raise ParameterError("rpm", args.rpm, "in [1, 400] rpm")
    if args.wob is not None and not 0.0 < check_finite("wob", args.wob) <= 1e7:
        raise ParameterError("wob", args.wob, "in (0, 1e7] N")
    preset = load_string_preset(args.preset)  # once: the object is passed on
    check_kept(args.keep, args.record_every, t_end, step, unit="s",
               what="communication point", context=f" at --step {step:g} s")
    if args.rpm is not None:  # the part of [1, 400] the preset's bit model accepts
        from .cosim import string_rpm_range

        lo, hi = string_rpm_range(preset, args.wob)
        if not lo <= args.rpm <= hi:
            raise ParameterError("--rpm", args.rpm, f"in [{lo:g}, {hi:g}] rpm for --preset "
                                 f"{args.preset} (the speeds whose steady rate of penetration "
                                 "and rotation the bit model accepts)")
    ad = None
    if args.wob_max is not None and (args.autodriller is None or args.autodriller[0] != "rop"):
        raise ParameterError("--wob-max", args.wob_max, "given only with --autodriller rop=M")
    if args.autodriller is not None:
        from ..physics.autodriller import AutodrillerParams

        if args.off_bottom:
            raise ParameterError("--autodriller", "=".join(map(str, args.autodriller)),
                                 "not given with --off-bottom (the bit must be on bottom)")
        mode, value = args.autodriller
        ad = AutodrillerParams(mode, value / 3600.0 if mode == "rop" else value,
                               **({"wob_max": args.wob_max} if args.wob_max else {}))
    motor = motor_of(args, preset, args.wob)
    sys_ = DrillingSystem.from_preset(preset, controller=args.controller, rpm=args.rpm,
                                      wob=args.wob, step=step, h_bit=min(step, 1e-3),
                                      off_bottom=args.off_bottom, start=args.start,
                                      autodriller=ad, motor=motor)
    res = run_window(sys_, t_end, args.record_every, args.keep)
    well = preset.well
    out = {"controller": args.controller, "preset": args.preset,
           **drilling_metrics(res, sys_.bit_params.a), "steps": res.steps,
           "wall_time": res.wall_time, "cells": sys_.string.cells,
           "kept": {"t_start": float(res.t[0]), "t_end": float(res.t[-1]),
                    "record_every": args.record_every, "keep": args.keep,
                    "rows": int(res.t.size), "complete": bool(res.t[0] <= 0.0)},
           "first_mode_hz": first_mode_hz(sys_.string.string, sys_.bit_params.I),
           "off_bottom": args.off_bottom, "start": args.start,
           "friction_static": well.friction_static,
           "friction_dynamic": well.friction_dynamic,
           "friction_work": sys_.strings.friction_work,
           "autodriller": None if ad is None else {
               "mode": ad.mode, "setpoint": args.autodriller[1],
               "setpoint_unit": "m/h" if ad.mode == "rop" else "N",
               "block_velocity_end": sys_.block_velocity, "wob_max": ad.wob_max},
           "real_time_factor": t_end / res.wall_time if res.wall_time > 0 else math.inf,
           **motor_metrics(motor, res)}
    if args.plot:
        from ..plotting.string import plot_string_system

        with Outputs() as o:
            plot_string_system(res, o.path(args.plot),
                               title=f"{args.controller}, {args.preset}, "
                               f"{'off bottom, ' if args.off_bottom else ''}"
                               f"{args.rpm or preset.rpm:g} rpm (in process)")
        out["plot"] = args.plot
    if args.json:
        print_json(out)
    else:
        print_table({k: ("" if v is None else v) for k, v in out.items()})
    return 0


PROCEDURE_CONFLICTS = ("rpm", "wob", "autodriller", "wob_max")


def run_procedure_cli(args) -> int:
    """``string run --procedure FILE``: the steps in process; per step its means over its
    second half; the figure with ``--plot``."""

    from ..physics.string import load_string_preset
    from ..studies.procedure import load_procedure, run_procedure

    for name in PROCEDURE_CONFLICTS:
        if getattr(args, name) is not None:
            raise ParameterError(f"--{name.replace('_', '-')}", getattr(args, name),
                                 "not given with --procedure (the file holds the set-points)")
    if args.off_bottom or args.start != "steady" or args.t_end != 60.0:
        raise ParameterError("--procedure", args.procedure, "without --off-bottom, --start "
                             "and --t-end (the file's [procedure] bottom and its steps)")
    _, step, _ = time_grid(1.0, args.step, 1e-5, 0.01)
    preset = load_string_preset(args.preset)
    proc = load_procedure(args.procedure)
    res, starts = run_procedure(preset, proc, controller=args.controller, step=step)
    return report_procedure(args, args.preset, res, proc, starts, "process")


def report_procedure(args, preset: str, res, proc, starts, through: str) -> int:
    """The output of a procedure run (``string run --procedure``, ``cosim --string P
    --procedure``): the summary (JSON or a table with a line per step) and the figure."""
    from ..studies.procedure import procedure_summary

    out = {"preset": preset, "procedure": args.procedure, "controller": args.controller,
           "through": through, **procedure_summary(res, proc, starts)}
    if args.plot:
        from ..plotting.procedure import plot_procedure

        how = "in process" if through == "process" else "through the FMUs"
        with Outputs() as o:
            plot_procedure(res, starts, [s.name for s in proc.steps], o.path(args.plot),
                           title=f"{preset}, {args.controller}: procedure "
                           f"{args.procedure} (bit {proc.bottom} bottom, {how})")
        out["plot"] = args.plot
    if args.json:
        print_json(out)
    else:
        print_table({k: v for k, v in out.items() if k not in ("steps", "units")})
        for st in out["steps"]:
            print(f"  {st['name']}: {st['t_start']:.1f}-{st['t_end']:.1f} s, "
                  f"{st['rpm']:.1f} rpm, torque {st['surface_torque']:.0f} N m, "
                  f"WOB {st['wob']:.0f} N, hook {st['hook_load']:.0f} N, "
                  f"block {st['block_speed_m_per_h']:.1f} m/h, "
                  f"off bottom {100 * st['off_bottom_fraction']:.0f} %")
    return 0
