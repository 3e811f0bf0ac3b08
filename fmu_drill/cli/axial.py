"""``fmu-drill axial simulate``: integrate the decoupled axial equation (27)-(28)."""

from __future__ import annotations

from ..studies.axial_summary import simulate_summary
from .common import (
    NPZ_OUT,
    PLOT_OUT,
    Outputs,
    add_axial_options,
    axial_from_args,
    method_numerics,
    print_json,
    print_table,
)
from .keep import add_keep_options, check_kept


def register(sub) -> None:
    p = sub.add_parser("axial", help="decoupled axial equation (27)-(28) with frozen delay")
    s = p.add_subparsers(dest="axial_command", metavar="ACTION")
    sim = s.add_parser(
        "simulate", help="integrate, measure the cycle, write .npz/.png/JSON",
        description="Integrate w1' = w2(t - tau) - w2, w2' = w1 + g(w2) from a small sine "
        "history and report the settled cycle (last half of the run). All quantities are "
        "dimensionless (MODEL.md section 3).")
    add_axial_options(sim)
    add_keep_options(sim, 1000.0, "time units (dimensionless)")
    sim.add_argument("--out", type=NPZ_OUT,
                     help="write the trajectory to this .npz file (in an existing folder)")
    sim.add_argument("--plot", type=PLOT_OUT,
                     help="write time series and phase portrait to this .png (.pdf, .svg) file")
    sim.add_argument("--json", action="store_true", help="print one JSON object")
    sim.set_defaults(func=run_simulate, numerics=method_numerics)
    p.set_defaults(func=lambda a: p.print_help())


def run_simulate(args) -> int:
    from ..errors import check_finite

    params, opts = axial_from_args(args)
    t_end = check_finite("t-end", args.t_end)
    if not 0 < t_end <= 1e7:
        from ..errors import ParameterError

        raise ParameterError("t-end", t_end, "in (0, 1e7]")
    h = min(opts.h, 0.5 * params.tau)  # the integrator's nominal (longest) step
    check_kept(args.keep, args.record_every, t_end, h, context=f" at h = {h:g}")
    tr, summary = simulate_summary(params, opts, t_end, args.w1_0, args.keep,
                                   args.record_every)
    with Outputs() as out:
        if args.out:
            tr.save(out.path(args.out))
            summary["out"] = args.out
        if args.plot:
            from ..plotting import plot_axial

            plot_axial(tr, out.path(args.plot))
            summary["plot"] = args.plot
    if args.json:
        print_json(summary)
    else:
        print_table(summary)
    return 0
