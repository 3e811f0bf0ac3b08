"""Shared option groups and output helpers of the command line."""

from __future__ import annotations

import argparse
import json
import sys

from ..jsonutil import json_clean as _clean
from ..ranges import AXIAL, FRICTIONS, METHOD


def add_axial_options(p: argparse.ArgumentParser, *, t_end: float = 400.0) -> None:
    g = p.add_argument_group("axial equation (27)-(28), dimensionless (MODEL.md section 3)")
    g.add_argument("--tau", type=float, required=True, help=AXIAL["tau"].help())
    g.add_argument("--lambda", dest="lambda_", type=float, required=True,
                   help=AXIAL["lambda_"].help())
    g.add_argument("--v0", type=float, required=True, help=AXIAL["v0"].help())
    g.add_argument("--method", choices=FRICTIONS, default="filippov",
                   help="friction treatment: exact Filippov (default), switch model, arctan")
    g.add_argument("--eps", type=float, default=METHOD["eps"].default, help=METHOD["eps"].help())
    g.add_argument("--eta", type=float, default=METHOD["eta"].default, help=METHOD["eta"].help())
    g.add_argument("--tau-s", dest="tau_s", type=float, default=METHOD["tau_s"].default,
                   help=METHOD["tau_s"].help())
    g.add_argument("--h", type=float, default=METHOD["h"].default, help=METHOD["h"].help())
    g.add_argument("--t-end", dest="t_end", type=float, default=t_end,
                   help=f"end of the integration in (0, 1e7] (default {t_end:g})")
    g.add_argument("--w1-0", dest="w1_0", type=float, default=None,
                   help="initial w1(0); default: constraint (34) w1(0) = -int w2 (I = 0)")


def axial_from_args(args):
    from ..physics.axial import AxialParams, MethodOptions

    params = AxialParams(args.tau, args.lambda_, args.v0)
    opts = MethodOptions(method=args.method, h=args.h, eps=args.eps, eta=args.eta,
                         tau_s=args.tau_s)
    return params, opts


def print_json(obj: dict) -> None:
    """One JSON object on stdout (non-finite numbers become null)."""
    json.dump(_clean(obj), sys.stdout, allow_nan=False)
    sys.stdout.write("\n")


def print_table(obj: dict) -> None:
    w = max(len(k) for k in obj)
    for k, v in obj.items():
        if isinstance(v, float):
            v = f"{v:.10g}"
        print(f"{k:<{w}}  {v}")
