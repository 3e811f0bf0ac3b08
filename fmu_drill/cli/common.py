"""Shared option groups and output helpers of the command line."""

from __future__ import annotations

import argparse
import json
import math
import sys

import numpy as np


def add_axial_options(p: argparse.ArgumentParser, *, t_end: float = 400.0) -> None:
    g = p.add_argument_group("axial equation (27)-(28), dimensionless (MODEL.md section 3)")
    g.add_argument("--tau", type=float, required=True,
                   help="frozen delay taubar > 0 (Hopf point pi/sqrt(2) = 2.2214; typical 2-10)")
    g.add_argument("--lambda", dest="lambda_", type=float, required=True,
                   help="bluntness number lambda > 0 (typical ~1-10)")
    g.add_argument("--v0", type=float, required=True,
                   help="scaled steady axial velocity vbar0 > 0 (Sigma is w2 = -v0)")
    g.add_argument("--method", choices=("filippov", "switch", "smooth"), default="filippov",
                   help="friction treatment: exact Filippov (default), switch model, arctan")
    g.add_argument("--eps", type=float, default=1e3,
                   help="arctan smoothing slope eps > 0 of (30) (method smooth; default 1e3)")
    g.add_argument("--eta", type=float, default=1e-4,
                   help="switch-model stick band half-width eta > 0 (default 1e-4)")
    g.add_argument("--tau-s", dest="tau_s", type=float, default=1e-3,
                   help="switch-model relaxation time tau_s > 0 in the band (default 1e-3)")
    g.add_argument("--h", type=float, default=0.01,
                   help="nominal RK4 step in (0, 1], capped at tau/2 (default 0.01)")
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


def _clean(o):
    if isinstance(o, dict):
        return {k: _clean(v) for k, v in o.items()}
    if isinstance(o, (list, tuple)):
        return [_clean(v) for v in o]
    if isinstance(o, (np.floating, float)):
        f = float(o)
        return f if math.isfinite(f) else None
    if isinstance(o, np.integer):
        return int(o)
    if isinstance(o, np.bool_):
        return bool(o)
    if isinstance(o, np.ndarray):
        return _clean(o.tolist())
    return o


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
