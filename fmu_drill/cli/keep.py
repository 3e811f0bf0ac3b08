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


MIN_ROWS = 10  # points of the settled run the measures need at least (SSI, extrema, ...)


def check_kept(keep: float | None, record_every: int, t_end: float, step: float,
               settle: float = 0.5, unit: str = "", what: str = "node",
               context: str = "") -> None:
    """Refuse ``--keep`` / ``--record-every`` that leave the measures of the settled run
    (its last ``1 - settle``) fewer than :data:`MIN_ROWS` recorded points, where the whole
    record would give them more; ``step`` is the recording step (for a variable-step
    integrator its nominal step, the longest, so the count is a lower bound). Before: SSI
    from one row, reported as 0.0."""
    import math

    from ..errors import ParameterError

    span = (1.0 - settle) * t_end
    full = math.floor(span / step + 1e-9) + 1
    need = min(MIN_ROWS, full)
    window = span if keep is None else min(span, keep)
    kept = math.floor(window / (step * record_every) + 1e-9) + 1
    if kept >= need:
        return
    u = f" {unit}" if unit else ""
    why = (f"the measures of the settled run need at least {need} {what}s of it; this keeps "
           f"{kept}{context}")
    if keep is not None and math.floor(window / step + 1e-9) + 1 < need:
        raise ParameterError("--keep", keep, f">= {(need - 1) * step * record_every:.3g}{u} "
                             f"or 'all' ({why})")
    every_max = max(1, math.floor(window / (step * (need - 1)) + 1e-9))
    raise ParameterError("--record-every", record_every, f"<= {every_max} ({why})")
