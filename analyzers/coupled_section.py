"""The Poincare section of a coupled-model cycle, for any bit-rock law (the period of a
settled run, the start of a shooting).

The section is chosen from what the law provides (:class:`~fmu_drill.physics.laws.base.
BitLaw`: its stuck and slip modes, and a Filippov sliding mode ``SLIDE`` of its kernel if it
has one), by what the cycle does:

* a cycle that sticks: the break-aways (an event from a stuck mode to a mode that is not
  stuck), exact event times;
* a cycle that does not stick, of a law with axial sliding (RGD): the entries into sliding
  from a slip mode, exact event times (the RGD cycles' section before the laws were units:
  :meth:`~fmu_drill.numerics.coupled_orbit.CoupledOrbit.entries`);
* otherwise: the upward crossings of phi' = 0 (the bit passing the drive speed from below),
  located between recorded nodes by the cubic through the four nodes around the crossing
  (error O(h^4); linear when an event lies among them).
"""

from __future__ import annotations

import math

import numpy as np

BREAKAWAY = "break-away (stuck -> slip)"
SLIDING_ENTRY = "entry into sliding"
UPWARD = "upward crossing of phi' = 0"


def sliding_mode(law) -> int | None:
    """The law's Filippov sliding mode of the axial contact (RGD: SLIDE), if it has one."""
    return getattr(law.kernel, "SLIDE", None)


def stuck_fraction(t: np.ndarray, mode: np.ndarray, law, t_from: float,
                   t_to: float = math.inf) -> float:
    """Fraction of [t_from, t_to] (recorded nodes) spent in the law's stuck modes (the mode
    leaving each node)."""
    inside = (t[:-1] >= t_from) & (t[1:] <= t_to + 1e-12 * (1.0 + abs(t_to)))
    stuck = np.isin(mode[:-1], law.stuck_modes) & inside
    dt = np.diff(t)
    total = dt[inside].sum()
    return float(dt[stuck].sum() / total) if total > 0 else 0.0


def _upward_crossings(t: np.ndarray, phip: np.ndarray, events_t: np.ndarray) -> np.ndarray:
    i = np.flatnonzero((phip[:-1] < 0.0) & (phip[1:] >= 0.0))
    out = np.empty(i.size)
    for k, j in enumerate(i):
        lin = t[j] - phip[j] * (t[j + 1] - t[j]) / (phip[j + 1] - phip[j])
        out[k] = lin
        if j < 1 or j + 2 >= t.size:
            continue
        sl = slice(j - 1, j + 3)
        if np.any((events_t >= t[j - 1]) & (events_t <= t[j + 2])):
            continue
        c = np.polyfit(t[sl] - t[j], phip[sl], 3)
        roots = np.roots(c)
        real = roots[np.abs(roots.imag) < 1e-12].real + t[j]
        real = real[(real >= t[j]) & (real <= t[j + 1])]
        if real.size:
            out[k] = float(real[np.argmin(np.abs(real - lin))])
    return out


def section_times(law, sticks: bool, events_t, events_from, events_to, t=None, phip=None):
    """(times, kind) of the section of a run (see the module's text): ``sticks`` says
    whether the cycle sticks; ``t``, ``phip`` (recorded nodes) are needed for the upward
    crossings only."""
    events_t = np.asarray(events_t, dtype=float)
    fr = np.asarray(events_from, dtype=int)
    to = np.asarray(events_to, dtype=int)
    if sticks:
        stuck = np.asarray(law.stuck_modes, dtype=int)
        sel = np.isin(fr, stuck) & ~np.isin(to, stuck)
        return events_t[sel], BREAKAWAY
    slide = sliding_mode(law)
    if slide is not None:
        sel = np.isin(fr, np.asarray(law.slip_modes, dtype=int)) & (to == slide)
        return events_t[sel], SLIDING_ENTRY
    if t is None or phip is None:
        return np.zeros(0), UPWARD
    return _upward_crossings(np.asarray(t, float), np.asarray(phip, float), events_t), UPWARD


def trajectory_section(tr, sticks: bool):
    """:func:`section_times` of a core trajectory (every node recorded)."""
    ev = tr.events
    if len(ev):
        et, ef, eto = ev["t"], ev["mode_from"], ev["mode_to"]
    else:
        et = ef = eto = np.zeros(0)
    return section_times(tr.law, sticks, et, ef, eto, tr.t, tr.phip)


def section_period(times: np.ndarray, n_last: int) -> tuple[float, float]:
    """(period, spread) from section times: the last interval and the max - min of the last
    ``n_last`` intervals ((nan, nan) with fewer than two crossings); as
    :func:`.coupled_floquet.measure_period` does with the entries into sliding."""
    if times.size < 2:
        return math.nan, math.nan
    d = np.diff(times)[-n_last:]
    return float(np.mean(d[-1:])), float(np.ptp(d))
