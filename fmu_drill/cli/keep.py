"""The options that choose what a long run keeps: ``--keep`` (a trailing window) and
``--record-every`` (decimation), the same on ``axial simulate``, ``coupled simulate``,
``cosim`` and the analyzers that simulate."""

from __future__ import annotations

from .common import Number


class KeepWindow(Number):
    """A window length > 0 (in ``unit``), or 'all' (None: the whole run)."""

    def __init__(self, unit: str = ""):
        super().__init__(0.0, None, lo_open=True, unit=unit)

    @property
    def allowed(self) -> str:
        return super().allowed + " or 'all'"

    def __call__(self, text: str):
        if isinstance(text, str) and text.strip().lower() == "all":
            return None
        return super().__call__(text)


def add_keep_options(p, default: float, unit: str, what: str = "node") -> None:
    """``--keep`` (trailing window, in ``unit``; 'all' keeps the whole run) and
    ``--record-every`` (keep every K-th ``what``)."""
    g = p.add_argument_group("what is kept of the run (memory stays bounded for any --t-end)")
    g.add_argument("--keep", type=KeepWindow("" if unit.startswith("time") else unit),
                   default=default, metavar="WINDOW",
                   help=f"keep the trailing WINDOW {unit} of the record (> 0, default "
                   f"{default:g}; 'all': the whole run, memory then grows with --t-end); the "
                   "measures use the settled part of the run inside the window, and the JSON "
                   "field 'kept' says what was kept")
    note = ("events are always kept; coarser dense output and measures" if what == "node"
            else "coarser metrics")
    g.add_argument("--record-every", dest="record_every", type=Number(1, None, integer=True),
                   default=1,
                   metavar="K", help=f"keep every K-th {what} (integer >= 1, default 1 = all; "
                   f"{note})")
