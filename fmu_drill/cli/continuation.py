"""``fmu-drill continuation``: follow the axial limit cycle (or a coupled-model cycle) as a
parameter moves; Hopf point, folds, threshold, multipliers along the branch.

Every input is checked before any work starts (one line, exit status 2).
"""

from __future__ import annotations

import argparse
import math

from ..errors import ParameterError, check_positive
from ..ranges import FRICTIONS
from .common import (
    PLOT_OUT,
    POSITIVE,
    PRESET,
    Number,
    NumberList,
    Outputs,
    print_json,
    print_table,
)

METHODS = FRICTIONS


def register(sub) -> None:
    p = sub.add_parser(
        "continuation", help="pseudo-arclength continuation of the axial cycle (Hopf, folds, "
        "threshold) or of a coupled-model cycle in omega0",
        description="Continue the limit cycle of the axial equation (27)-(28) with (34) "
        "(dimensionless, MODEL.md section 3) in taubar from its Hopf point (detected), or in "
        "lambda or vbar0 from the cycle at --tau; or (--model coupled) the cycle of a coupled "
        "preset in omega0. Prints the Hopf point, the folds, the threshold taubar* and the "
        "branch.")
    p.add_argument("--model", choices=("axial", "coupled"), default="axial",
                   help="axial (default) or coupled")
    g = p.add_argument_group("axial model (dimensionless)")
    g.add_argument("--lambda", dest="lambda_", type=POSITIVE, default=10.0,
                   help="bluntness number lambda > 0 (default 10)")
    g.add_argument("--v0", type=POSITIVE, default=1.0,
                   help="scaled steady axial velocity vbar0 > 0 (default 1)")
    g.add_argument("--param", choices=("tau", "lambda", "v0"), default="tau",
                   help="continuation parameter: tau (default; from the Hopf point), lambda or "
                   "v0 (from the cycle at --tau)")
    g.add_argument("--tau", type=POSITIVE, default=4.5,
                   help="delay taubar > 0 of the start cycle for --param lambda|v0 (default 4.5)")
    g.add_argument("--tau-min", dest="tau_min", type=POSITIVE, default=0.5,
                   help="smallest taubar > 0 followed (--param tau; default 0.5)")
    g.add_argument("--tau-max", dest="tau_max", type=POSITIVE, default=30.0,
                   help="largest taubar > tau-min followed (--param tau; default 30)")
    g.add_argument("--p-min", dest="p_min", type=POSITIVE, default=None,
                   help="smallest lambda or v0 > 0 followed (--param lambda|v0; default p/4)")
    g.add_argument("--p-max", dest="p_max", type=POSITIVE, default=None,
                   help="largest lambda or v0 > p-min followed (default 4 p)")
    g.add_argument("--method", choices=METHODS, default="filippov",
                   help="friction treatment: filippov (default), switch or smooth")
    g.add_argument("--eps", type=POSITIVE, default=100.0,
                   help="arctan smoothing slope eps > 0 of (30) for --method smooth (default 100)")
    g.add_argument("--eta", type=POSITIVE, default=1e-4,
                   help="stick-band half-width eta > 0 of the switch model (--method switch; "
                   "default 1e-4)")
    g.add_argument("--m", type=Number(16, 5000, integer=True), default=100,
                   help="history samples m in [16, 5000], fixed along the branch (default "
                   "100; also the uniform knots of the coupled shooting window)")
    g.add_argument("--h", type=Number(1e-4, 0.1), default=0.01,
                   help="integrator step in [1e-4, 0.1] (dimensionless time; default 0.01)")
    g.add_argument("--ds-max", dest="ds_max", type=POSITIVE, default=0.12,
                   help="largest arclength step > 0 (history samples weighted 1/(m+1); "
                   "default 0.12)")
    g.add_argument("--threshold-tol", dest="threshold_tol", type=Number(1e-8, 1.0), default=1e-3,
                   help="tolerance of the threshold bisection in (0, 1] (default 1e-3)")
    g.add_argument("--fig9", type=PLOT_OUT, default=None,
                   help="write Fig 9 (period against delay from the branch, slope) to this PNG")
    g.add_argument("--threshold-curve", dest="threshold_curve",
                   type=NumberList(POSITIVE), default=None,
                   help="comma-separated lambdas > 0: the threshold curve taubar*(lambda) "
                   "(one branch per lambda), printed and drawn with --curve-plot")
    g.add_argument("--curve-plot", dest="curve_plot", type=PLOT_OUT, default=None,
                   help="PNG of the threshold curve")
    c = p.add_argument_group("coupled model (--model coupled)")
    c.add_argument("--preset", type=PRESET, default="anti-resonance",
                   help="coupled preset whose cycle is followed (default anti-resonance)")
    c.add_argument("--omega-min", dest="omega_min", type=POSITIVE, default=1.0,
                   help="smallest omega0 > 0 (dimensionless top speed; default 1.0)")
    c.add_argument("--omega-max", dest="omega_max", type=POSITIVE, default=2.5,
                   help="largest omega0 > omega-min (default 2.5)")
    c.add_argument("--corrector", choices=("shooting", "simulation"), default="shooting",
                   help="shooting (default): Newton shooting on the period map with "
                   "pseudo-arclength steps, follows unstable cycles; simulation: each point "
                   "a settled simulation (stable cycles only, a check)")
    c.add_argument("--dw", type=Number(1e-4, 1.0), default=None,
                   help="omega0 step in [1e-4, 1]: the largest per point for shooting "
                   "(default 0.025), the natural step for simulation (halved near changes; "
                   "default 0.1)")
    c.add_argument("--settle", type=POSITIVE, default=40.0,
                   help="time units simulated at least per point > 0, then until the Poincare "
                   "period has converged (default 40)")
    c.add_argument("--settle-max", dest="settle_max", type=POSITIVE, default=400.0,
                   help="time units simulated at most per point, in [settle, 1e5] "
                   "(default 400)")
    c.add_argument("--from-rest", dest="from_rest", action="store_true",
                   help="start from the bit at rest (the start-up of drilling) instead of a "
                   "small perturbation of steady rotation: reaches a stick-slip cycle that "
                   "small perturbations do not (Coulomb friction); for a law without delay")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--plot", type=PLOT_OUT, default=None,
                   help="write the branch figure to this PNG file")
    p.add_argument("--no-progress", dest="no_progress", action="store_true",
                   help="no progress bar on stderr")
    p.set_defaults(func=run)


def _check(args) -> None:
    if args.model not in ("axial", "coupled"):
        raise ParameterError("model", args.model, "axial or coupled")
    if args.model == "coupled":  # --preset: a listed name or a .toml path (its type)
        from fmu_drill_analyzers.continuation import check_interval

        check_interval("omega", args.omega_min, args.omega_max)
        if args.dw is not None and not 1e-4 <= args.dw <= 1.0:
            raise ParameterError("dw", args.dw, "in [1e-4, 1]")
        if args.corrector not in ("shooting", "simulation"):
            raise ParameterError("corrector", args.corrector, "shooting or simulation")
        if not 16 <= args.m <= 5000:
            raise ParameterError("m", args.m, "in [16, 5000]")
        check_positive("settle", args.settle)
        if not args.settle <= args.settle_max <= 1e5:
            raise ParameterError("settle-max", args.settle_max, f"in [settle, 1e5] = "
                                 f"[{args.settle:g}, 1e5]")
        if args.from_rest:
            _rest_law(args.preset)
        return
    from fmu_drill_analyzers.continuation import Settings, check_interval, check_method, check_param

    check_method(args.method)
    check_param(args.param)
    check_positive("lambda", args.lambda_)
    check_positive("v0", args.v0)
    check_positive("eps", args.eps)
    check_positive("eta", args.eta)
    check_positive("tau", args.tau)
    if args.param == "tau":
        check_interval("tau", args.tau_min, args.tau_max)
    else:
        p0 = args.lambda_ if args.param == "lambda" else args.v0
        lo = p0 / 4 if args.p_min is None else args.p_min
        hi = 4 * p0 if args.p_max is None else args.p_max
        check_interval("p", lo, hi)
        if not lo <= p0 <= hi:
            raise ParameterError("p range", f"[{lo:g}, {hi:g}]", f"a range containing "
                                 f"{args.param} = {p0:g}")
    Settings(m=args.m, h=args.h, ds_max=args.ds_max, ds=min(0.05, args.ds_max),
             threshold_tol=args.threshold_tol).check()
    if args.threshold_curve is not None:
        _lambdas(args.threshold_curve)


def _lambdas(text) -> list[float]:
    if isinstance(text, list):  # parsed by its type (NumberList)
        return [check_positive("threshold-curve lambda", v) for v in text]
    try:
        vals = [float(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise ParameterError("threshold-curve", text, "comma-separated numbers > 0") from None
    if not vals:
        raise ParameterError("threshold-curve", text, "at least one lambda > 0")
    return [check_positive("threshold-curve lambda", v) for v in vals]


def _rest_law(preset) -> None:
    """--from-rest: the preset's law must not read a delayed value (a bit at rest has no
    angle 2 pi/n back)."""
    from ..physics.coupled import load_preset
    from ..physics.laws import law_of

    law = law_of(load_preset(preset))
    if law.kernel.DELAYED:
        raise ParameterError("from-rest", True, f"a preset whose law reads no delayed value "
                             f"(law {law.name} reads the delayed depth of cut: start from "
                             "its default history)")


def _coupled(args, progress: bool) -> int:
    hist = None
    if args.from_rest:
        from ..physics.coupled import as_dimensionless, load_preset
        from ..physics.laws.base import rest_history

        hist = rest_history(as_dimensionless(load_preset(args.preset)))
    if args.corrector == "shooting":
        from fmu_drill_analyzers.coupled_shooting import continue_shooting, coupled_summary

        br = continue_shooting(args.preset, args.omega_min, args.omega_max, m=args.m,
                               dw_max=args.dw or 0.025, progress=progress, history=hist)
        extra = coupled_summary(br, _start_omega(br))
    else:
        from fmu_drill_analyzers.coupled_continuation import continue_coupled, settled_summary

        br = continue_coupled(args.preset, args.omega_min, args.omega_max, args.dw or 0.1,
                              settle=args.settle, settle_max=args.settle_max,
                              progress=progress, history=hist)
        extra = settled_summary(br, _start_omega(br))
    if args.plot:
        with Outputs() as out:
            br.plot(out.path(args.plot))
    d = {**br.to_dict(), **extra}
    if args.json:
        print_json(d)
    else:
        print_table({"preset": args.preset, **{k: d[k] for k in (
            "loses_stability", "starts_to_stick", "n_points", "end_reason")}})
    return 0


def _start_omega(br) -> float:
    """omega0 of the point the branch started from (the preset's)."""
    return next((q.value for q in br.points if q.how.startswith("start")), br.points[0].value)


def run(args: argparse.Namespace) -> int:
    _check(args)  # all input errors before any work
    progress = not args.no_progress
    if args.model == "coupled":
        return _coupled(args, progress)
    from fmu_drill_analyzers.continuation import (
        Settings,
        continue_branch,
        fig9_from_branch,
        summary,
        threshold_curve,
    )

    cfg = Settings(m=args.m, h=args.h, ds_max=args.ds_max, ds=min(0.05, args.ds_max),
                   threshold_tol=args.threshold_tol)
    if args.param == "tau":
        br = continue_branch(args.lambda_, args.v0, param="tau", p_min=args.tau_min,
                             p_max=args.tau_max, method=args.method, eps=args.eps,
                             settings=cfg, progress=progress, eta=args.eta)
    else:
        p0 = args.lambda_ if args.param == "lambda" else args.v0
        lo = p0 / 4 if args.p_min is None else args.p_min
        hi = 4 * p0 if args.p_max is None else args.p_max
        br = continue_branch(args.lambda_, args.v0, param=args.param, tau=args.tau, p_min=lo,
                             p_max=hi, method=args.method, eps=args.eps, settings=cfg,
                             progress=progress, direction=0, eta=args.eta)
    with Outputs() as files:  # the figures appear only when everything succeeded
        if args.plot:
            br.plot(files.path(args.plot))
        if args.fig9 and args.param == "tau":
            fig9_from_branch(br, files.path(args.fig9))
        d = {**br.to_dict(), **summary(br)}
        if args.threshold_curve is not None:
            curve = threshold_curve(_lambdas(args.threshold_curve), args.v0, args.method,
                                    args.eps, cfg, progress=progress)
            d["threshold_curve"] = curve
            if args.curve_plot:
                from ..plotting.continuation import plot_threshold_curve

                curve["label"] = args.method
                plot_threshold_curve([curve], files.path(args.curve_plot))
    if args.json:
        print_json(d)
    else:
        out = {k: d[k] for k in ("parameter", "orbit", "hopf_tau", "threshold_tau",
                                 "grazing", "n_points", "end_reason")}
        if d["threshold_tau"] is None and br.threshold is not None:
            out["threshold"] = br.threshold.how
        out["folds"] = ", ".join(f"{x:.9f}" for x in d["folds"]) or "none"
        if d.get("slope_points"):
            out["slope dT/dtau (tau in [4, 10])"] = d["slope_mean"]
        out["branch time [s]"] = d["timings"].get("branch_s", math.nan)
        print_table(out)
    return 0
