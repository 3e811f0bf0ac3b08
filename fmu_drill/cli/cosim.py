"""``fmu-drill build`` and ``fmu-drill cosim``: the FMUs and their co-simulation (docs/fmi.md)."""

from __future__ import annotations

from ..errors import ParameterError, check_finite
from .common import (
    LAW,
    NPZ_OUT,
    PLOT_OUT,
    PRESET,
    STRING_PRESET,
    InDir,
    InFile,
    Number,
    OutDir,
    Outputs,
    Patterns,
    print_json,
    print_table,
    time_grid,
)
from .keep import add_keep_options, check_kept
from .string import add_motor_options

RPM_RANGE = (1.0, 400.0)  # --rpm [rev/min]


def register(sub) -> None:
    b = sub.add_parser("build", help="build DrillBit.fmu, TopDrive.fmu and DrillString.fmu "
                       "(FMI 2.0 CS)",
                       description="Build the FMUs from models/ with pythonfmu; each carries "
                       "the parts of fmu_drill it needs and runs in any Python host with numpy "
                       "and scipy.")
    b.add_argument("--out", type=OutDir(), default=".",
                   help="output folder, existing or new in an existing folder (default: the "
                   "current folder); the FMUs appear there only when the build succeeds")
    b.add_argument("--law", type=LAW, default="rgd",
                   help="the DrillBit's bit-rock law (see `fmu-drill laws`; default rgd): its "
                   "parameters become the FMU's")
    b.add_argument("--fmi", choices=("2", "3"), default="2",
                   help="FMI version: 2 (default: DrillBit.fmu, TopDrive.fmu, DrillString.fmu) "
                   "or 3 (FMI 3.0 co-simulation through pythonfmu3: <Name>_fmi3.fmu, and the "
                   "systems' SSP files *_fmi3.ssp; docs/fmi.md, \"FMI 3.0\")")
    b.set_defaults(func=run_build)

    c = sub.add_parser("cosim", help="co-simulate DrillBit + TopDrive with the fmpy master",
                       description="Fixed-step co-simulation of the DrillBit FMU (bit-rock "
                       "model, SI) and the TopDrive FMU (inertia, torque limit, controller). "
                       "Metrics (MODEL.md section 7) over the second half of the run.")
    c.add_argument("--controller", choices=("stiff", "softspeed", "ztorque"),
                   default=None, help="top-drive controller (default softspeed; not with "
                   "--ssp)")
    c.add_argument("--preset", type=PRESET, default=None,
                   help="SI preset of the drilling system (a name of `fmu-drill presets`, or a "
                   "path to a .toml file); default: the FMU's built-in field-like set")
    c.add_argument("--t-end", dest="t_end", type=Number(0.0, 1e5, lo_open=True, unit="s"),
                   default=None,
                   help="simulated time in (0, 1e5] s (default 20, or the SSP file's stopTime)")
    c.add_argument("--step", type=Number(1e-6, 0.1, unit="s"), default=1e-3,
                   help="communication step in [1e-6, 0.1] s (default 1e-3)")
    c.add_argument("--algorithm", choices=("gauss-seidel", "jacobi"), default=None,
                   help="coupling (default gauss-seidel; not with --ssp, which runs "
                   "Gauss-Seidel in the order of the file)")
    c.add_argument("--fmus", type=InDir("DrillBit.fmu", "TopDrive.fmu"), default=None,
                   help="existing folder with DrillBit.fmu and TopDrive.fmu (`fmu-drill build "
                   "--out DIR`); default: a cache, built when missing")
    c.add_argument("--string", type=STRING_PRESET, default=None, metavar="PRESET",
                   help="run the three-FMU system TopDrive + DrillString + DrillBit of this "
                   "string preset (models/presets/strings, e.g. well-3km; see `fmu-drill "
                   "presets`) instead of the two-FMU system; --t-end defaults to 60 s; JSON "
                   "adds first_mode_hz [Hz] and stick_slip_period [s] (null when the bit does "
                   "not stick)")
    c.add_argument("--rpm", type=Number(*RPM_RANGE, unit="rpm"), default=None,
                   help="with --string: surface speed set-point in [1, 400] rpm (default: "
                   "the preset's); where the bit model of the preset accepts only part of it "
                   "(a slow speed at a light weight), the message gives that part")
    c.add_argument("--wob", type=Number(0.0, 1e7, lo_open=True, unit="N"), default=None,
                   help="with --string: weight on bit in (0, 1e7] N (default: the preset's)")
    c.add_argument("--off-bottom", dest="off_bottom", action="store_true", default=None,
                   help="with --string: the bit off bottom: TopDrive + DrillString (no DrillBit "
                   "FMU), the hook holds the string (at rest axially), the bit's lumped "
                   "inertia is the string's end inertia, the wall friction of the preset's "
                   "well on (as `fmu-drill string run --off-bottom`); not with --wob")
    c.add_argument("--start", choices=("steady", "rest"), default=None,
                   help="with --string: initial state, steady (drilling, or off bottom "
                   "rotating at the set-point; default) or rest (the top drive and the string "
                   "at rest: a start-up)")
    c.add_argument("--procedure", type=InFile(".toml"), default=None, metavar="FILE",
                   help="with --string: run a driller's procedure through the FMUs (the file "
                   "of `fmu-drill string run --procedure`: [[step]] tables of a duration and "
                   "set-points, docs/string.md 'Procedures'): the TopDrive's set-point and "
                   "its axial channel (the autodriller, or the block by hand) set at each "
                   "step; the summary per step and, with --plot, the procedure's figure; not "
                   "with --rpm, --wob, --off-bottom, --start, --t-end, --out")
    add_motor_options(c)
    c.add_argument("--ssp", type=InFile(".ssp", ".ssd"), default=None, metavar="FILE",
                   help="run this SSP 1.0 system (.ssp archive or .ssd) of any FMI 2.0 or "
                   "any FMI 3.0 co-simulation FMUs (all of one version) instead of the "
                   "built-in system; --t-end defaults to the file's stopTime; FMI 2.0: a "
                   "discarded step is rolled back and halved where the FMUs can save their "
                   "state; FMI 3.0: Gauss-Seidel in the file's order, no rollback")
    c.add_argument("--record", type=Patterns(), default=None, metavar="PATTERNS",
                   help="with --ssp: comma-separated 'instance.variable' patterns (globs) of "
                   "the outputs to record (default: every output but exported Jacobians)")
    c.add_argument("--json", action="store_true", help="print one JSON object")
    c.add_argument("--plot", type=PLOT_OUT,
                   help="write the time series to this .png (.pdf, .svg) file")
    c.add_argument("--out", type=NPZ_OUT, help="write the recorded trajectory to this .npz file")
    add_keep_options(c, 100.0, "s", "communication point")
    c.set_defaults(func=run_cosim, numerics=("step", "algorithm"))


def run_build(args) -> int:
    import os
    import tempfile
    from pathlib import Path

    from ..cosim.build import build_fmus

    out = Path(args.out)

    def unwritable(exc: OSError) -> ParameterError:
        why = exc.strerror or type(exc).__name__
        return ParameterError("--out", args.out, f"a folder this process can write ({why}"
                              f"{': ' + exc.filename if exc.filename else ''})")

    try:  # checked before the (minute-long) build: the folder and a file in it
        out.mkdir(exist_ok=True)
        stack = tempfile.TemporaryDirectory(prefix=".fmu-drill-build-", dir=out)
    except OSError as exc:
        raise unwritable(exc) from None
    # build beside the final place, move the FMUs there only when every build succeeded
    with stack as tmp:
        if getattr(args, "fmi", "2") == "3":
            from ..cosim.build3 import build_fmus3, write_fmi3_ssps

            built = build_fmus3(tmp, law=args.law)
            built.update(write_fmi3_ssps(tmp, law=args.law))
        else:
            built = build_fmus(tmp, law=args.law)
        paths = {}
        for name, path in built.items():
            paths[name] = out.resolve() / Path(path).name
            try:
                os.replace(path, paths[name])
            except OSError as exc:
                for done in list(paths.values())[:-1]:  # all or none
                    Path(done).unlink(missing_ok=True)
                raise unwritable(exc) from None
    for name, path in paths.items():
        print(f"{name}: {path}")
    return 0


# options of the built-in systems that an SSP file defines itself
NOT_WITH_SSP = ("string", "controller", "preset", "algorithm", "rpm", "wob", "fmus",
                "off_bottom", "start", "procedure", "flow", "no_motor")


def check_combination(args) -> None:
    """Options that the chosen system would silently ignore are refused (one line, exit 2)."""
    if args.ssp:
        for name in NOT_WITH_SSP:
            if getattr(args, name) is not None:
                raise ParameterError(f"--{name.replace('_', '-')}", getattr(args, name),
                                     "not given with --ssp "
                                     "(the SSP file defines its FMUs, their parameters and "
                                     "their coupling)")
        return
    if args.record is not None:
        raise ParameterError("--record", args.record, "given only with --ssp")
    if args.procedure is not None:
        for name in ("rpm", "wob", "off_bottom", "start", "t_end", "out"):
            if getattr(args, name) is not None:
                raise ParameterError(f"--{name.replace('_', '-')}", getattr(args, name),
                                     "not given with --procedure (the file holds the "
                                     "set-points, the bottom and the durations)")
    if args.string is None:
        for name in ("rpm", "wob", "off_bottom", "start", "procedure", "flow", "no_motor"):
            if getattr(args, name) is not None:
                shown = name if name in ("rpm", "wob") else f"--{name.replace('_', '-')}"
                raise ParameterError(shown, getattr(args, name), "given only with --string")
    if args.off_bottom and args.wob is not None:
        raise ParameterError("--wob", args.wob, "not given with --off-bottom (no weight on "
                             "the bit)")


def progress_bar(quiet: bool):
    """(progress(k, total), bar()): a tqdm bar of communication steps on stderr, opened at
    the first call (after the FMUs are open), none with ``quiet`` (--json) or without tqdm;
    ``bar()`` is it or None."""
    state = {"bar": None}

    def progress(k, total):
        if quiet:
            return
        if state["bar"] is None:
            try:
                from tqdm import tqdm
            except ImportError:  # pragma: no cover
                return
            state["bar"] = tqdm(total=total, unit="step", leave=False)
        state["bar"].n = k
        state["bar"].refresh()

    return progress, lambda: state["bar"]


def run_cosim(args) -> int:
    from ..cosim.system import cosimulate

    check_combination(args)
    if args.ssp:
        return run_ssp_file(args)
    args.controller = args.controller or "softspeed"
    args.algorithm = args.algorithm or "gauss-seidel"
    default_t = 60.0 if args.string else 20.0
    t_end, step, n = time_grid(default_t if args.t_end is None else args.t_end, args.step,
                               1e-6, 0.1)
    check_kept(args.keep, args.record_every, t_end, step, unit="s",
               what="communication point", context=f" at --step {step:g} s")
    if args.string:  # every input checked before any FMU is built or run
        check_string_args(args)
    progress, bar = progress_bar(args.json)

    from ..cosim.master import CosimError
    from ..errors import NumericalError

    if args.string and args.procedure is not None:
        return run_string_procedure(args, step, progress, bar)
    if args.string:
        return run_string(args, t_end, step, bar, progress)
    try:
        with fmu_errors_once():
            res, summary = cosimulate(args.controller, args.preset, t_end, step,
                                      args.algorithm, fmus=args.fmus, progress=progress,
                                      record_every=args.record_every, keep=args.keep)
    except CosimError as exc:  # an FMU refused a step: reported naming --step (exit 2)
        raise NumericalError(str(exc)) from None
    finally:
        if bar() is not None:
            bar().close()
    with Outputs() as out:
        if args.out:
            res.save(out.path(args.out))
            summary["out"] = args.out
        if args.plot:
            from ..plotting import plot_cosim

            plot_cosim(res, out.path(args.plot),
                       title=f"{args.controller}, {args.preset or 'default'}")
            summary["plot"] = args.plot
    if args.json:
        print_json(summary)
    else:
        print_table(summary)
    return 0


def run_ssp_file(args) -> int:
    """``cosim --ssp FILE``: any SSP system; summary with the final value of every output.
    The file is read, checked and unpacked once (``read_ssp``) and that system is run."""
    from ..cosim.master import CosimError
    from ..cosim.master3 import run_system3
    from ..cosim.ssp_reader import read_ssp, run_ssp

    step = check_finite("step", args.step)
    if not 1e-6 <= step <= 0.1:
        raise ParameterError("step", step, "in [1e-6, 0.1] s")
    # every defect of the file before any FMU starts; its FMUs all FMI 2.0 or all 3.0
    with read_ssp(args.ssp, fmi="any") as system:
        t_end = args.t_end if args.t_end is not None else (
            system.stop_time - system.start_time if system.stop_time is not None else None)
        if t_end is None:
            raise ParameterError("t-end", None, "given: the SSP file has no stopTime")
        t_end = check_finite("t-end", t_end)
        if not 0 < t_end <= 1e5:
            raise ParameterError("t-end", t_end, "in (0, 1e5] s")
        check_kept(args.keep, args.record_every, t_end, step, unit="s",
                   what="communication point", context=f" at --step {step:g} s")
        progress, bar = progress_bar(args.json)
        try:
            with fmu_errors_once():
                run = run_system3 if system.fmi == "3.0" else run_ssp
                res, summary = run(system, t_end, step, record_every=args.record_every,
                                   keep=args.keep, progress=progress, record=(
                    [p.strip() for p in args.record.split(",") if p.strip()]
                    if args.record else None))
        except CosimError as exc:  # the system failed while running: one line, status 1
            import sys

            print(f"fmu-drill: error: {args.ssp}: {' '.join(str(exc).split())}",
                  file=sys.stderr)
            return 1
        finally:
            if bar() is not None:
                bar().close()
    with Outputs() as out:
        if args.out:
            res.save(out.path(args.out))
            summary["out"] = args.out
        if args.plot:
            from ..plotting.cosim import plot_records

            plot_records(res, out.path(args.plot), title=f"{summary['system']} ({args.ssp})")
            summary["plot"] = args.plot
    if args.json:
        print_json(summary)
    else:
        print_table({k: v for k, v in summary.items() if k != "final"})
        print_table(summary["final"])
    return 0


class fmu_errors_once:  # noqa: N801 - used as ``with fmu_errors_once():``
    """An FMU's error messages are part of the one error line the command prints
    (CosimError carries them): while a co-simulation runs, the master's logger does not
    print them a second time (its warnings still show)."""

    def __enter__(self):
        import logging

        self.log = logging.getLogger("fmu_drill.cosim.master")
        self.filter = lambda record: record.levelno < logging.ERROR
        self.log.addFilter(self.filter)
        return self

    def __exit__(self, *exc):
        self.log.removeFilter(self.filter)
        return False


def check_string_args(args) -> None:
    """--string with --preset or with a --fmus folder lacking DrillString.fmu: refused; the
    preset loads (values in range), once: ``args.string_preset`` is passed on."""
    from pathlib import Path

    from ..physics.string import load_string_preset

    if args.preset is not None:
        raise ParameterError("preset", args.preset, "not given with --string (the string "
                             "preset carries the bit, rock and top-drive values)")
    if args.fmus is not None and not (Path(args.fmus) / "DrillString.fmu").is_file():
        raise ParameterError("fmus", args.fmus, "a folder with DrillString.fmu too for "
                             "--string (`fmu-drill build --out DIR`)")
    args.string_preset = load_string_preset(args.string)  # once: passed on
    from ..cosim.string_system import string_values, well_values

    string_values(args.string_preset.string)  # what the DrillString FMU takes (sections,
    well_values(args.string_preset)  # survey stations): refused before any FMU is built
    lo, hi = string_rpm_range(args.string_preset, args.wob)
    if args.rpm is not None and not lo <= args.rpm <= hi:
        at = f" at --wob {args.wob:g} N" if args.wob is not None else ""
        raise ParameterError("--rpm", args.rpm, f"in [{lo:g}, {hi:g}] rpm for --string "
                             f"{args.string}{at} (the speeds whose steady rate of penetration "
                             "and rotation the bit model accepts)")
    from .string import motor_of

    args.motor = motor_of(args, args.string_preset, args.wob)  # the four-FMU system
    if args.motor is not None and args.fmus is not None and not (
            Path(args.fmus) / "MudMotor.fmu").is_file():
        raise ParameterError("fmus", args.fmus, "a folder with MudMotor.fmu too for the motor "
                             f"of --string {args.string} (`fmu-drill build --out DIR`)")


def string_rpm_range(preset, wob: float | None) -> tuple[float, float]:
    """The --rpm interval [rev/min] the bit model of a string preset accepts at this weight
    (``SIParams.omega_range``) within the option's [1, 400], rounded inwards to 4 digits."""
    import math

    from ..numerics.drilling_system import preset_system

    try:
        _, _, bit, _ = preset_system(preset, wob=wob)
    except ParameterError as exc:
        if exc.name == "W0" and wob is not None:
            raise ParameterError("--wob", wob, exc.allowed) from None
        raise
    lo, hi = (w * 30.0 / math.pi for w in bit.omega_range())
    return _digits4(max(lo, RPM_RANGE[0]), math.ceil), _digits4(min(hi, RPM_RANGE[1]),
                                                                   math.floor)


def _digits4(x: float, rounding) -> float:
    """``x`` to 4 significant digits, rounded by ``rounding`` (math.ceil: never below x) unless
    it has no more digits than that."""
    import math

    unit = 10.0 ** (math.floor(math.log10(x)) - 3)
    q = x / unit
    q = round(q) if abs(q - round(q)) < 1e-9 else rounding(q)
    return float(f"{q * unit:.4g}")


def run_string_procedure(args, step: float, progress, bar) -> int:
    """``cosim --string P --procedure F``: the procedure through the FMUs
    (studies/procedure.py, ``through="fmus"``), reported as ``string run --procedure``."""
    from ..cosim.master import CosimError
    from ..errors import NumericalError
    from ..studies.procedure import load_procedure, run_procedure
    from .string import report_procedure

    proc = load_procedure(args.procedure)  # checked before any FMU is built or run
    try:
        with fmu_errors_once():
            res, starts = run_procedure(args.string_preset, proc, controller=args.controller,
                                        step=step, through="fmus", fmus=args.fmus,
                                        progress=None if args.json else
                                        (lambda t, total: progress(int(t / step),
                                                                   int(total / step))))
    except CosimError as exc:
        raise NumericalError(str(exc)) from None
    finally:
        if bar() is not None:
            bar().close()
    return report_procedure(args, args.string, res, proc, starts, "fmus")


def run_string(args, t_end: float, step: float, bar, progress) -> int:
    """``cosim --string PRESET``: the three-FMU system (docs/fmi.md); ``bar()`` gives the
    progress bar, if one was opened."""
    from ..cosim.master import CosimError
    from ..cosim.string_system import as_system_result, cosimulate_string
    from ..errors import NumericalError

    try:
        with fmu_errors_once():
            res, summary = cosimulate_string(args.string_preset, args.controller, args.rpm,
                                             args.wob, t_end, step, fmus=args.fmus,
                                             algorithm=args.algorithm, progress=progress,
                                             record_every=args.record_every, keep=args.keep,
                                             off_bottom=bool(args.off_bottom),
                                             start=args.start or "steady",
                                             motor=args.motor)
    except CosimError as exc:  # an FMU refused a step: reported naming --step (exit 2)
        raise NumericalError(str(exc)) from None
    finally:
        if bar() is not None:
            bar().close()
    with Outputs() as out:
        if args.out:
            res.save(out.path(args.out))
            summary["out"] = args.out
        if args.plot:
            from ..plotting.string import plot_string_system

            plot_string_system(as_system_result(res), out.path(args.plot),
                               title=f"{args.controller}, {args.string}, "
                               f"{'off bottom, ' if args.off_bottom else ''}"
                               f"{summary['rpm']:g} rpm "
                               f"({'two' if args.off_bottom else 'four' if args.motor else 'three'}"
                               " FMUs)")
            summary["plot"] = args.plot
    if args.json:
        print_json(summary)
    else:
        print_table({k: ("" if v is None else v) for k, v in summary.items()})
    return 0
