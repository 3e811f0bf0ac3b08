"""An outside analyzer plugin (proves the interface): the period of a long simulation.

Install it (``pip install tests/plugins``) or register it under the entry-point group
``fmu_drill.analyzers``; it then shows up in ``fmu-drill plugins`` and ``fmu-drill analyze``.
"""

from fmu_drill_analyzers import AnalysisResult, AnalyzerInfo, hookimpl

NAME = "simulation-period"


@hookimpl
def fmu_drill_analyzers():
    return [AnalyzerInfo(NAME, "period of a long simulation (example third-party plugin)")]


@hookimpl
def fmu_drill_analyzer_options(name, parser):
    if name == NAME:
        parser.add_argument("--t-sim", dest="t_sim", type=float, default=200.0,
                            help="simulated time in (0, 1e5] (default 200)")


@hookimpl
def fmu_drill_analyze(name, problem, guess, settings):
    if name != NAME:
        return None
    from fmu_drill.errors import check_range
    from fmu_drill.numerics.integrators import simulate
    from fmu_drill.numerics.measure import measure

    t_sim = check_range("t_sim", settings.get("t_sim", 200.0), 1.0, 1e5)
    tr = simulate(problem.params, problem.options, t_end=t_sim)
    m = measure(tr)
    sel = tr.t >= tr.t[-1] - m.period
    params, opts = problem.describe()
    return AnalysisResult(NAME, bool(m.bounded and m.period_spread < 1e-6), period=m.period,
                          orbit_t=tr.t[sel] - tr.t[sel][0], orbit_w1=tr.w1[sel],
                          orbit_w2=tr.w2[sel], diagnostics={"t_sim": t_sim},
                          params=params, options=opts)
