"""The options that choose what a long run keeps: ``--keep`` (a trailing window) and
``--record-every`` (decimation), the same on ``axial simulate``, ``coupled simulate``,
``cosim`` and the analyzers that simulate."""

from __future__ import annotations

import argparse
import math


def _keep_value(text: str):
    if text.strip().lower() == "all":
        return None
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"invalid value {text!r}: a time > 0 or 'all'") from None
    if not (math.isfinite(v) and v > 0):
        raise argparse.ArgumentTypeError(f"invalid value {text!r}: a time > 0 or 'all'")
    return v


def _every_value(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"invalid value {text!r}: an integer >= 1") from None
    if v < 1:
        raise argparse.ArgumentTypeError(f"invalid value {text!r}: an integer >= 1")
    return v


def add_keep_options(p, default: float, unit: str, what: str = "node") -> None:
    """``--keep`` (trailing window, in ``unit``; 'all' keeps the whole run) and
    ``--record-every`` (keep every K-th ``what``)."""
    g = p.add_argument_group("what is kept of the run (memory stays bounded for any --t-end)")
    g.add_argument("--keep", type=_keep_value, default=default, metavar="WINDOW",
                   help=f"keep the trailing WINDOW {unit} of the record (> 0, default "
                   f"{default:g}; 'all': the whole run, memory then grows with --t-end); the "
                   "measures use the settled part of the run inside the window, and the JSON "
                   "field 'kept' says what was kept")
    note = ("events are always kept; coarser dense output and measures" if what == "node"
            else "coarser metrics")
    g.add_argument("--record-every", dest="record_every", type=_every_value, default=1,
                   metavar="K", help=f"keep every K-th {what} (integer >= 1, default 1 = all; "
                   f"{note})")
