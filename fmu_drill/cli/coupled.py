"""``fmu-drill coupled simulate`` and ``fmu-drill presets``: the coupled model (8)-(11)."""

from __future__ import annotations

import argparse

from ..ranges import DIM, FRICTIONS, METHOD
from .common import (
    LAW,
    NPZ_OUT,
    PLOT_OUT,
    PRESET,
    Number,
    Outputs,
    Text,
    method_numerics,
    print_json,
    print_table,
)
from .keep import add_keep_options, check_kept


def register(sub) -> None:
    p = sub.add_parser("coupled", help="coupled axial-torsional model (8)-(11), state-"
                       "dependent delay, stick phase, bit bouncing")
    s = p.add_subparsers(dest="coupled_command", metavar="ACTION")
    sim = s.add_parser(
        "simulate", help="integrate, measure the drilling regime, write JSON/.npz/.png",
        description="Integrate (8)-(11) from a perturbed steady state and report the metrics "
        "of the settled second half of the run (dimensionless, MODEL.md section 2; SI presets "
        "are converted and their metrics reported in SI).",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    sim.add_argument("--preset", type=PRESET,
                     help="preset name (see `fmu-drill presets`), or a path to a .toml file")
    sim.add_argument("--law", type=LAW, default=None,
                     help="bit-rock law (see `fmu-drill laws`; default: the preset's, else "
                     "rgd); without --preset and the six rgd numbers, the law's default SI "
                     "parameters with --set NAME=VALUE")
    sim.add_argument("--set", dest="set_params", action="append", default=[], metavar="N=V",
                     type=Text(r"[A-Za-z_][A-Za-z0-9_]*=[^=\s]+", "NAME=VALUE",
                               ("", "mu_s", "=0.1", "mu_s=", "a b=1")),
                     help="an SI parameter of the law or the BHA (`fmu-drill laws` lists them "
                     "with units and ranges), with --law and no --preset; repeatable")
    g = sim.add_argument_group("dimensionless parameters of rgd (all six, instead of --preset)")
    g.add_argument("--n", type=Number.of(DIM["n"]), help=DIM["n"].help())
    g.add_argument("--psi", type=Number.of(DIM["psi"]), help=DIM["psi"].help())
    g.add_argument("--lambda", dest="lambda_", type=Number.of(DIM["lambda_"]),
                   help=DIM["lambda_"].help())
    g.add_argument("--beta", type=Number.of(DIM["beta"]), help=DIM["beta"].help())
    g.add_argument("--omega0", type=Number.of(DIM["omega0"]), help=DIM["omega0"].help())
    g.add_argument("--v0", type=Number.of(DIM["v0"]), help=DIM["v0"].help())
    o = sim.add_argument_group("run")
    o.add_argument("--t-end", dest="t_end", type=Number(0.0, 1e6, lo_open=True), default=None,
                   help="end time (dimensionless) in (0, 1e6]; default: the preset's, else 300")
    o.add_argument("--method", choices=FRICTIONS, default="filippov",
                   help="friction treatment on u' + v0 = 0")
    o.add_argument("--h", type=Number.of(METHOD["h"]), default=None,
                   help="RK4 step in (0, 1] (default 0.1/sqrt(n psi), at most tau_n0/8)")
    o.add_argument("--frozen", action="store_true",
                   help="freeze the delay at tau_n0 (no stick, no lift-off: equation (8) "
                   "with a constant delay)")
    o.add_argument("--settle", type=Number(0.0, 0.95), default=0.5,
                   help="fraction of the run discarded before measuring, in [0, 0.95]")
    o.add_argument("--json", action="store_true", help="print one JSON object")
    o.add_argument("--plot", type=PLOT_OUT,
                   help="write the time series to this .png (.pdf, .svg) file")
    o.add_argument("--out", type=NPZ_OUT, help="write the trajectory to this .npz file")
    o.add_argument("--no-progress", action="store_true", help="no progress bar")
    add_keep_options(sim, 1000.0, "time units (dimensionless)")
    sim.set_defaults(func=run_simulate, numerics=method_numerics)
    p.set_defaults(func=lambda a: p.print_help())
    pr = sub.add_parser("presets", help="list the parameter presets (models/presets/*.toml)")
    pr.add_argument("--json", action="store_true", help="print one JSON object")
    pr.set_defaults(func=run_presets)


def _params(args):
    """(dimensionless parameters, SI parameters or None, the preset's [run] table)."""
    from ..errors import ParameterError
    from ..physics.coupled import DimParams, load_preset, preset_info
    from ..physics.laws import get, law_of

    dims = ("n", "psi", "lambda_", "beta", "omega0", "v0")
    given = [d for d in dims if getattr(args, d) is not None]
    if args.preset and (given or args.set_params):
        extra = ["--" + d.rstrip("_") for d in given] + (["--set"] if args.set_params else [])
        raise ParameterError("--preset", args.preset, "given alone (not with " +
                             ", ".join(extra) + ")")
    if args.preset:
        p = load_preset(args.preset)
        law = law_of(p)
        if args.law is not None and args.law != law.name:
            raise ParameterError("--law", args.law, f"the preset's law {law.name!r} (or "
                                 "omitted)")
        run = preset_info(args.preset).get("run", {})
        si = p if isinstance(p, law.si_class) else None
        return (p.to_dimensionless() if si else p), si, run
    if args.law is not None and not given:
        si = law_si_params(get(args.law), args.set_params)
        return si.to_dimensionless(), si, {}
    if args.set_params:
        raise ParameterError("--set", args.set_params[0], "used with --law (the law's SI "
                             "parameters; not with the dimensionless numbers)")
    if args.law not in (None, "rgd"):
        raise ParameterError("--law", args.law, "rgd with --n --psi --lambda --beta --omega0 "
                             "--v0 (other laws: --preset or --set)")
    missing = [d for d in dims if getattr(args, d) is None]
    if missing:
        raise ParameterError("--" + missing[0].rstrip("_"), None,
                             "given (either --preset NAME, --law NAME [--set N=V], or all of "
                             "--n --psi --lambda --beta --omega0 --v0)")
    return DimParams(*(getattr(args, d) for d in dims)), None, {}


def law_si_params(law, settings: list[str]):
    """The SI parameters of ``law``: the defaults of its parameter table and of the BHA's
    (the field preset's), with ``NAME=VALUE`` settings (checked against the table)."""
    from dataclasses import fields

    from ..errors import ParameterError
    from ..physics.laws import BHA

    table = {**law.parameters, **BHA}
    values = {name: r.default for name, r in table.items()}
    for item in settings:
        name, sep, text = item.partition("=")
        name = name.strip()
        if not sep or name not in table:
            raise ParameterError("--set", item, f"NAME=VALUE with NAME one of "
                                 f"{', '.join(table)} (law {law.name})")
        r = table[name]
        try:
            value = float(text)
        except ValueError:
            raise ParameterError(f"--set {name}", text, r.interval()) from None
        values[name] = r.check(int(value) if r.integer and value == int(value) else value,
                               f"--set {name}")
    names = [f.name for f in fields(law.si_class)]
    return law.si_class(**{k: values[k] for k in names})


def run_simulate(args) -> int:
    from ..errors import check_range
    from ..numerics.coupled_integrator import (
        CoupledOptions,
        default_keep_nodes,
        default_step,
        simulate,
    )
    from ..numerics.metrics import coupled_metrics

    p, si, run = _params(args)
    t_end = args.t_end if args.t_end is not None else float(run.get("t_end", 300.0))
    check_range("t-end", t_end, 0.0, 1e6, lo_open=True)
    settle = check_range("settle", args.settle, 0.0, 0.95)
    opts = CoupledOptions(method=args.method, h=args.h, frozen=args.frozen)
    h = opts.h if opts.h is not None else default_step(p)
    check_kept(args.keep, args.record_every, t_end, h, settle, context=f" at h = {h:.3g}")
    # a numerical failure (NumericalError) is reported by the CLI naming the options given
    tr = simulate(p, opts, t_end, progress=not (args.no_progress or args.json),
                  record_stride=args.record_every, keep=args.keep,
                  keep_nodes=None if args.keep is None else default_keep_nodes())
    m = coupled_metrics(tr, settle=settle, si=si)
    summary = {"preset": args.preset, "law": tr.law.name, "params": p.to_dict(),
               "tau_n0": p.tau_n0,
               "method": opts.method, "frozen": opts.frozen, "t_end": float(t_end),
               "h": tr.options["h"]}
    summary.update(m.to_dict())
    summary.update({"steps": tr.steps,
                    "events": int(len(tr.events) + tr.window.get("dropped_events", 0)),
                    "wall_time": tr.wall_time, "kept": dict(tr.window, events=len(tr.events))})
    with Outputs() as out:
        if args.out:
            tr.save(out.path(args.out))
            summary["out"] = args.out
        if args.plot:
            from ..plotting import plot_coupled

            plot_coupled(tr, out.path(args.plot), metrics=m, title=args.preset)
            summary["plot"] = args.plot
    if args.json:
        print_json(summary)
    else:
        flat = {k: v for k, v in summary.items() if k != "params"}
        flat.update({f"param {k}": v for k, v in p.to_dict().items()})
        print_table({k: ("" if v is None else v) for k, v in flat.items()})
    return 0


def run_presets(args) -> int:
    from ..physics.coupled import list_presets, preset_info, presets_dir
    from ..physics.string import list_string_presets

    items = list_presets()
    strings = list_string_presets()
    if args.json:
        print_json({"folder": str(presets_dir()),
                    "presets": [{"name": n, "description": d,
                                 "kind": preset_info(n).get("preset", {}).get("kind", ""),
                                 "law": preset_info(n).get("preset", {}).get("law", "rgd")}
                                for n, d in items]
                    + [{"name": n, "description": d, "kind": "string", "length": L}
                       for n, d, L in strings]})
        return 0
    if not items:
        print(f"no presets in {presets_dir()}")
        return 0
    w = max(len(n) for n, _ in items)
    for n, d in items:
        print(f"{n:<{w}}  {d}")
    for n, d, L in strings:
        print(f"{n:<{w}}  {L:.0f} m  {d}")
    return 0
