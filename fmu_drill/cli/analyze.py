"""``fmu-drill analyze NAME``: run one analyzer plugin; ``fmu-drill analyze figure FIG``.

One sub-command per analyzer found by the plugin manager (built-ins: shooting, floquet, dfm,
fdm), each with the common options and the analyzer's own (hook
``fmu_drill_analyzer_options``). A method that fails is reported as a result with
``converged: false`` and a ``reason`` (exit status 1), never as a traceback.
"""

from __future__ import annotations

import argparse

from ..ranges import AXIAL, FRICTIONS, METHOD
from .common import (
    JSON_OUT,
    PLOT_OUT,
    POSITIVE,
    PRESET,
    STRING_PRESET,
    InFile,
    Number,
    OutFile,
    Outputs,
    method_numerics,
    print_json,
    print_table,
)

FIGURES = ("fig4", "fig7", "fig8", "fig9")
COMMON = {"tau", "lambda_", "v0", "method", "eps", "eta", "tau_s", "h", "no_constraint",
          "json", "plot", "out_json", "func", "command", "analyze_command", "figure", "out",
          "cli_parser", "numerics"}


class KList:
    """argparse type of --sweep: comma-separated integers K in [1, 512]."""

    __name__ = "K list"
    allowed = "comma-separated integers in [1, 512], e.g. 1,2,4,8"

    def __call__(self, text: str) -> list[int]:
        try:
            ks = [int(x) for x in str(text).split(",") if x.strip()]
        except ValueError:
            raise argparse.ArgumentTypeError(
                f"{text!r} is not a list of integers; allowed: {self.allowed}") from None
        if not ks:
            raise argparse.ArgumentTypeError(f"{text!r} is empty; allowed: {self.allowed}")
        if not all(1 <= k <= 512 for k in ks):
            raise argparse.ArgumentTypeError(f"{text!r} is out of range; allowed: "
                                             f"{self.allowed}")
        return ks


# Types (with the allowed ranges) of the built-in analyzers' own options, by destination: the
# parser refuses a bad value before any work starts (the analyzers check them again).
PLUGIN_TYPES = {
    "m": Number(8, 20000, integer=True),
    "tol": Number(1e-14, 1e-2),
    "max_iter": Number(1, 500, integer=True),
    "harmonics": Number(1, 512, integer=True),
    "kappa": POSITIVE,
    "samples": Number(4, 65536, integer=True),
    "n_nodes": Number(16, 200000, integer=True),
    "t_end": Number(10.0, 1e5, lo_open=True),
    "sweep": KList(),
    "trajectory": InFile(".npz"),
    "hb_figure": OutFile(".png", ".pdf", ".svg"),
    "preset": PRESET,
    # the stability analyzer (its ranges are checked again by the library)
    "string_preset": STRING_PRESET,
    "fmax": Number(0.0, 1000.0, lo_open=True, unit="Hz"),
    "rpm": Number(1.0, 400.0, unit="rpm"),
    "wob": Number(0.0, 1e7, lo_open=True, unit="N"),
    "bit_fmu": InFile(".fmu"),
}


def _common(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("axial equation (27)-(28), dimensionless (MODEL.md section 3)")
    g.add_argument("--tau", type=Number.of(AXIAL["tau"]), default=4.5,
                   help="frozen delay taubar > 0 (Hopf point pi/sqrt(2) = 2.2214; default 4.5)")
    g.add_argument("--lambda", dest="lambda_", type=Number.of(AXIAL["lambda_"]), default=10.0,
                   help="bluntness number lambda > 0 (default 10)")
    g.add_argument("--v0", type=Number.of(AXIAL["v0"]), default=1.0,
                   help="scaled velocity vbar0 > 0 (default 1)")
    g.add_argument("--method", choices=FRICTIONS, default=None,
                   help="friction treatment (default filippov; smooth for fdm)")
    g.add_argument("--eps", type=Number.of(METHOD["eps"]), default=None,
                   help="arctan slope eps > 0 of (30) (default 1e3; 100 for fdm)")
    g.add_argument("--eta", type=Number.of(METHOD["eta"]), default=1e-4,
                   help="switch-model band eta > 0")
    g.add_argument("--tau-s", dest="tau_s", type=Number.of(METHOD["tau_s"]), default=1e-3,
                   help="switch-model relaxation time tau_s > 0")
    g.add_argument("--h", type=Number.of(METHOD["h"]), default=0.01,
                   help="RK4 step in (0, 1] (default 0.01)")
    g.add_argument("--no-constraint", dest="no_constraint", action="store_true",
                   help="drop the constraint (34) w1(0) = -int w2: cycles form a continuum")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--plot", type=PLOT_OUT, default=None,
                   help="write a PNG (.pdf, .svg) of the result to this file")
    p.add_argument("--out-json", dest="out_json", type=JSON_OUT, default=None,
                   help="write the full result (with the orbit) as JSON to this file")


def register(sub) -> None:
    from fmu_drill_analyzers.manager import analyzers, default_manager

    p = sub.add_parser("analyze", help="limit-cycle analyzers (plugins) and the paper's figures",
                       description="Run an analyzer plugin on the axial equation, or draw a "
                       "figure of the paper (fig4, fig7, fig8, fig9).")
    s = p.add_subparsers(dest="analyze_command", metavar="ANALYZER")
    pm = default_manager()
    for name, (info, _plugin) in analyzers(pm).items():
        a = s.add_parser(name, help=info.summary, description=info.summary)
        _common(a)
        pm.hook.fmu_drill_analyzer_options(name=name, parser=a)
        for action in a._actions:
            if action.dest in PLUGIN_TYPES and action.dest not in COMMON:
                action.type = PLUGIN_TYPES[action.dest]
        a.set_defaults(func=run_analyzer, analyzer=name, numerics=method_numerics)
    f = s.add_parser("figure", help="draw one figure of the paper: " + ", ".join(FIGURES))
    f.add_argument("figure", choices=FIGURES, help="fig4 cycle and zones; fig7 coexisting "
                   "cycles; fig8 multipliers; fig9 period against delay")
    f.add_argument("--out", type=PLOT_OUT, default=None,
                   help="PNG (.pdf, .svg) file in an existing folder (default FIG.png)")
    f.add_argument("--json", action="store_true", help="print the figure's numbers as JSON")
    f.set_defaults(func=run_figure)
    p.set_defaults(func=lambda a: p.print_help())


def _problem(args):
    from fmu_drill_analyzers.problem import AxialProblem

    from fmu_drill.physics.axial import AxialParams, MethodOptions

    method = args.method or ("smooth" if args.analyzer == "fdm" else "filippov")
    eps = args.eps if args.eps is not None else (100.0 if args.analyzer == "fdm" else 1e3)
    opts = MethodOptions(method=method, h=args.h, eps=eps, eta=args.eta, tau_s=args.tau_s)
    return AxialProblem(AxialParams(args.tau, args.lambda_, args.v0), opts,
                        not args.no_constraint)


def run_analyzer(args) -> int:
    from fmu_drill_analyzers.manager import analyze

    problem = _problem(args)
    settings = {k: v for k, v in vars(args).items() if k not in COMMON and k != "analyzer"}
    with Outputs() as out:
        for action in args.cli_parser._actions:  # outputs the analyzer writes itself
            if isinstance(action.type, OutFile) and settings.get(action.dest):
                settings[action.dest] = out.path(settings[action.dest])
        res = analyze(args.analyzer, problem, None, **settings)
        if args.out_json:
            res.write_json(out.path(args.out_json))
        if args.plot:
            res.plot(out.path(args.plot))
    d = res.to_dict()
    if args.json:
        print_json(d)
    else:
        short = {k: v for k, v in d.items() if k not in ("multipliers", "diagnostics",
                                                           "params", "options")}
        if d.get("multipliers"):
            short["largest_multipliers"] = [complex(*z) for z in d["multipliers"][:3]]
        for k in ("iterations", "residual_norm", "sigma_min", "rank_deficiency", "estimate",
                  "true_cycle", "relative_error", "error_vs_k"):
            if k in d["diagnostics"]:
                short[k] = d["diagnostics"][k]
        print_table(short)
    return 0 if res.converged else 1


def run_figure(args) -> int:
    from fmu_drill_analyzers import figures

    final = args.out or f"{args.figure}.png"
    with Outputs() as out:
        data = getattr(figures, args.figure)(out.path(final), progress=not args.json)
    data["out"] = final
    if args.json:
        print_json(data)
    else:
        print_table({k: v for k, v in data.items() if not isinstance(v, (list, dict))})
    return 0
