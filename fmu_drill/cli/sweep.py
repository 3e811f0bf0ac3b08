"""``fmu-drill sweep MODEL ...`` and ``fmu-drill regime-map FILE``: parameter sweeps and maps.

Every check (parameter names, ranges of the grid, the output file, the resume file, the
scheduler) is made before the first point runs; bad input prints one line and exits 2.
"""

from __future__ import annotations

from .common import PRESET, InFile, Number, OutFile, Text, print_json, print_table

_NAME = r"[A-Za-z_][A-Za-z0-9_.]*"
GRID = Text(rf"{_NAME}=[^=\s]+", "NAME=START:STOP:N[:log] or NAME=V1,V2,...",
            ("", "tau", "=1:2:3", "tau=", "tau = 1"))
SETTING = Text(rf"{_NAME}=[^=\s]+", "NAME=VALUE", ("", "h", "=0.1", "h="))
ADDRESS = Text(r"(tcp|tls|inproc|ws|wss|ucx)://\S+|[^\s:/]+:\d+",
               "a scheduler address tcp://HOST:PORT (or HOST:PORT)",
               ("", "localhost", "tcp:/x", "not an address"))
ANALYZER = Text(r"[a-z][a-z0-9-]*", "an analyzer name (see `fmu-drill plugins`)",
                ("", "Bad Name", "shooting!"))
AXIS = Text(_NAME, "a parameter name of the sweep", ("", "1x", "a b"))
TITLE = Text(r"\S.*", "a non-empty title", ("", " "))

GRID_HELP = ("NAME=START:STOP:N: N values from START to STOP (START < STOP, N >= 1; N = 1 "
             "needs START = STOP), append :log for geometric spacing; NAME=V1,V2,... gives "
             "the values. Repeat for a Cartesian product (the first --grid varies slowest "
             "and is the vertical axis of --map)")


def register(sub) -> None:
    p = sub.add_parser(
        "sweep", help="run a model over a grid or a list of parameter points (local pool or "
        "dask), streamed to a resumable JSON-lines file",
        description="Run MODEL at every point of a grid (--grid, repeatable: Cartesian "
        "product) and/or a list (--list FILE), each point in its own process, each finished "
        "point written at once as one JSON line (params, every output, error). A killed "
        "sweep continues with --resume. Parameter names: axial: tau, lambda, v0 (and "
        "method, h, eps, eta, tau_s, t_end, w1_0, settle, constraint); coupled with a "
        "dimensionless preset: n, psi, lambda, beta, omega0, v0; with an SI preset (field) "
        "and cosim: a, n, eps, zeta, sigma, l, mu, gamma, I, M, C, W0 [N], Omega0 [rad/s], "
        "rpm (surface speed, rev/min), wob (weight on bit, N); run settings t_end, h, "
        "method, frozen, settle (coupled), controller, t_end [s], step [s], algorithm, "
        "topdrive.<field> (cosim). See docs/studies.md.")
    p.add_argument("model", choices=("axial", "coupled", "cosim"),
                   help="axial: equation (27)-(28) (dimensionless); coupled: model (8)-(11) "
                   "from a preset with metrics and regime label; cosim: the DrillBit + "
                   "TopDrive FMUs (SI)")
    p.add_argument("--grid", action="append", default=[], metavar="NAME=START:STOP:N", type=GRID,
                   help=GRID_HELP)
    p.add_argument("--list", dest="list_file", metavar="FILE",
                   type=InFile(".jsonl", ".json", ".csv"),
                   help="points from a file: JSON lines (one object of parameter values per "
                   "line) or CSV with a header row of names; combined with --grid as a "
                   "product")
    p.add_argument("--set", action="append", default=[], metavar="NAME=VALUE", type=SETTING,
                   help="a setting shared by every point (e.g. --set h=0.004), part of the "
                   "sweep's identity")
    p.add_argument("--preset", default=None, type=PRESET,
                   help="base parameters (coupled: default anti-resonance, dimensionless or "
                   "SI; cosim: an SI preset, default field); see `fmu-drill presets`")
    p.add_argument("--analyzer", default=None, type=ANALYZER,
                   help="run an analyzer per point: axial: shooting, floquet, dfm, fdm; "
                   "coupled: coupled-floquet (on the simulated orbit)")
    p.add_argument("--t-end", dest="t_end", type=Number(0.0, 1e7, lo_open=True), default=None,
                   help="end time of every point in (0, 1e7]: dimensionless for axial "
                   "(default 400) and coupled (default: the preset's, else 300), seconds for "
                   "cosim (default 20)")
    p.add_argument("--out", default=None, type=OutFile(".jsonl"),
                   help="JSON-lines result file (default sweep-MODEL.jsonl); must not exist "
                   "unless --resume")
    p.add_argument("--resume", action="store_true",
                   help="continue the sweep in --out: finished points are kept, the others "
                   "run (a file of another sweep is refused)")
    p.add_argument("--workers", type=Number(1, 1024, integer=True), default=None,
                   help="local worker processes, integer in [1, 1024] (default: all cores)")
    p.add_argument("--scheduler", default=None, metavar="ADDRESS", type=ADDRESS,
                   help="run on a dask.distributed scheduler (tcp://HOST:PORT) instead of the "
                   "local pool (needs fmu-drill[dask]); checked with a 3 s connect timeout")
    p.add_argument("--map", dest="map_png", default=None, metavar="F.png", type=OutFile(".png"),
                   help="after the sweep, draw the regime map of a two-parameter coupled "
                   "sweep to this PNG (as `fmu-drill regime-map`)")
    p.add_argument("--json", action="store_true", help="print one JSON object (summary)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=run_sweep_cmd)

    m = sub.add_parser(
        "regime-map", help="draw the regime map of a two-parameter coupled sweep",
        description="Colour every point of a coupled-model sweep file by its regime label "
        "(stick-slip, bit-bouncing, torsional oscillation, anti-resonance, equilibrium; "
        "failed points grey) with contours of the stick-slip severity SSI = (max - min)/(2 "
        "mean) of the bit speed. SI sweeps in rpm and wob are drawn as surface speed "
        "[rev/min] against weight on bit [kN].")
    m.add_argument("file", type=InFile(".jsonl"),
                   help="sweep file written by `fmu-drill sweep coupled`")
    m.add_argument("--out", default=None, type=OutFile(".png"),
                   help="PNG file (default: FILE with .png)")
    m.add_argument("--x", default=None, type=AXIS,
                   help="parameter on the horizontal axis (default: the second grid parameter)")
    m.add_argument("--y", default=None, type=AXIS,
                   help="parameter on the vertical axis (default: the first grid parameter)")
    m.add_argument("--title", default=None, type=TITLE, help="figure title")
    m.add_argument("--json", action="store_true", help="print one JSON object (counts)")
    m.set_defaults(func=run_regime_map)


def _settings(items: list[str]) -> dict:
    from ..errors import ParameterError
    from ..studies.sweep import parse_grid

    out = {}
    for text in items:
        ax = parse_grid(text)
        if len(ax.values) != 1:
            raise ParameterError("--set", text, "NAME=VALUE (one value)")
        out[ax.name] = ax.values[0]
    return out


def run_sweep_cmd(args) -> int:
    from pathlib import Path

    from ..errors import ParameterError
    from ..studies.sweep import SweepSpec, build_points, parse_grid, read_list, run_sweep

    axes = [parse_grid(g) for g in args.grid]
    rows = read_list(args.list_file) if args.list_file else None
    points = build_points(axes, rows)
    spec = SweepSpec(args.model, preset=args.preset, t_end=args.t_end, analyzer=args.analyzer,
                     fixed=tuple(_settings(args.set).items()))
    out = Path(args.out or f"sweep-{args.model}.jsonl")
    if args.map_png:
        if args.model != "coupled" or len(axes) != 2:
            raise ParameterError("--map", args.map_png, "used with a coupled sweep over "
                                 "exactly two --grid parameters")
        if not args.map_png.lower().endswith(".png"):
            raise ParameterError("--map", args.map_png, "a .png file name")
    summary = run_sweep(spec, points, out, workers=args.workers, scheduler=args.scheduler,
                        resume=args.resume, progress=not (args.no_progress or args.json))
    res = summary.to_dict()
    if args.map_png:
        from ..studies.regime_map import regime_map

        info = regime_map(out, args.map_png, x=axes[1].name, y=axes[0].name)
        res["map"] = args.map_png
        res["regimes"] = info["counts"]
    if args.json:
        print_json(res)
    else:
        print_table({k: (v if not isinstance(v, dict) else ", ".join(
            f"{a} {b}" for a, b in v.items())) for k, v in res.items()})
    if summary.points and summary.failed == summary.points:  # no result at all: say so
        import sys

        from ..studies.sweep import first_error

        why = " ".join(str(first_error(out) or "").split())[:300]
        print(f"fmu-drill: error: every point of the sweep failed (the first: {why}); the "
              f"records are in {out}", file=sys.stderr)
        return 1
    return 0


def run_regime_map(args) -> int:
    from pathlib import Path

    from ..studies.regime_map import regime_map

    out = args.out or str(Path(args.file).with_suffix(".png"))
    info = regime_map(args.file, out, x=args.x, y=args.y, title=args.title)
    info["out"] = out
    if args.json:
        print_json(info)
    else:
        print_table({"out": out, "x": info["x"], "y": info["y"], "points": info["points"],
                     **{f"regime {k}": v for k, v in info["counts"].items()}})
    return 0
