"""One run of the decoupled axial equation (27)-(28) and the numbers it measures (the
settled cycle, the invariant I, the work), shared by ``fmu-drill axial simulate`` and the main
job's axial stage. Dimensionless (MODEL.md section 3)."""

from __future__ import annotations


def simulate_summary(params, opts, t_end, w1_0=None, keep=None, record_every=1):
    """(trajectory, summary dict) of a run to ``t_end`` from the default sine history."""
    from ..numerics.integrators import (
        AxialIntegrator,
        advance_with_progress,
        check_work,
        default_keep_nodes,
    )
    from ..numerics.measure import measure

    steps = check_work(params, opts, t_end, "t-end")
    integ = AxialIntegrator(params, opts, w1_0=w1_0, record_stride=record_every, keep=keep,
                            keep_nodes=None if keep is None else default_keep_nodes())
    advance_with_progress(integ, t_end, steps)
    tr = integ.trajectory()
    m = measure(tr)
    summary = {"method": opts.method, "tau": params.tau, "lambda": params.lambda_,
               "v0": params.v0, "t_end": tr.t[-1]}
    summary.update(m.to_dict())
    summary.update({"invariant": integ.invariant(), "invariant0": integ.invariant0,
                    "invariant_drift": abs(integ.invariant() - integ.invariant0),
                    "events": int(len(tr.events) + integ.dropped_events),
                    "steps": integ.steps, "wall_time": integ.wall_time,
                    "kept": dict(tr.window, events=int(len(tr.events))),
                    "units": "dimensionless"})
    return tr, summary
