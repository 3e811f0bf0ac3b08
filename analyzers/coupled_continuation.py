"""The coupled-model cycle in omega0 by *settled simulations*: a point type of the
continuation core without a Jacobian (``fmu-drill continuation --model coupled --corrector
simulation``, the check of the Newton shooting of :mod:`.coupled_shooting`).

A point is a simulation of the coupled model of the preset's bit-rock law (RGD: (8)-(11),
state-dependent delay, stick, lift-off; any law of the registry: its modes and events;
:class:`~fmu_drill.numerics.coupled_integrator.CoupledIntegrator`) from the previous point's
last delay window (its history, shifted in time), run until its Poincare period has
converged: the last ``N_PERIODS`` intervals between crossings of the section agree to
``tol`` T at two checks ``CHUNK`` apart, after at least ``settle`` and at most
``settle_max`` time units (:func:`_settle`). The section comes from the law's modes
(:mod:`.coupled_section`): the break-aways (stuck -> slip) of a cycle that sticks, else the
entries into sliding (RGD), else the upward crossings of phi' = 0. A run still converging at
``settle_max`` (the spread falling steadily, already below ``DECAY_SPREAD`` T) counts as
settled: near a loss of stability the slowest multiplier tends to 1 and the time to settle
diverges. The Floquet multipliers of a cycle that does not stick come from the Jacobians
along the recorded orbit (:func:`.coupled_floquet.coupled_floquet`, the variational DDE
with saltation); on a run that is still converging they are accurate to about 1e-2 only. A
cycle that sticks (the velocity-weakening bit's stick-slip) has none here (nan; stable
because it settled; the shooting corrector computes them).

The core takes natural steps in omega0 (:meth:`SettledOrbit.correct_at`): a run that does
not settle, fails, or changes kind (sticks while the start cycle does not, or stops
sticking while it does) is a failed corrector, the step is halved down to ``dw_min`` and
the leg ends there with the run's reason. A settled simulation follows only stable cycles:
what changes between two points is bracketed, not located, and it cannot tell the end of a
branch from a jump to a coexisting attractor (its lower end on the anti-resonance preset,
~1.381, runs falling into stick-slip, lies above the true end of the cycle found by shooting,
1.3719, where the entry into sliding reaches F = lambda). ``multiplier_crossing``: where the
largest modulus of the fully settled points, extrapolated linearly from the last three at an
end, reaches 1 (if within four steps).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace

import numpy as np

from fmu_drill.errors import ParameterError, check_positive, check_range
from fmu_drill.numerics.coupled_integrator import (
    CoupledIntegrator,
    CoupledOptions,
    IntegrationError,
)
from fmu_drill.physics.coupled import as_dimensionless, load_preset
from fmu_drill.physics.laws import law_of

from . import arclength as core
from .arclength import Failure, PointType, Solution
from .branch import Branch, Point, crossing_kind
from .coupled_floquet import coupled_floquet, orbit_from_trajectory
from .coupled_section import section_period, stuck_fraction, trajectory_section


@dataclass
class CoupledPoint:
    """What one settled run measured."""

    omega0: float
    period: float
    settled: bool
    stable: bool
    max_multiplier: float
    min_bit_speed: float
    stick_fraction: float
    period_spread: float
    multipliers: list = field(default_factory=list)
    reason: str = ""
    simulated: float = math.nan  # time units simulated until the period converged
    decay: float = math.nan  # spread factor per CHUNK when still converging at settle_max


def _window_history(tr, span: float, omega0: float):
    """s -> (u, u', phi, phi') on [-span, 0] from the end of ``tr`` (u shifted so that
    u(0) = 0: the depth translation), for the next point's drive speed ``omega0``: the bit at
    rest in ``tr`` (phi' = -omega0 of ``tr``) is at rest in the history (phi' = -omega0),
    and the bit never turns backwards (phi' >= -omega0); the rest is ``tr`` as it is."""
    t_end = float(tr.t[-1])
    rest = -float(tr.params.omega0) * (1.0 - 1e-12)

    def hist(s):
        x = t_end + np.asarray(s, dtype=float)
        base = [tr(x, k) for k in ("u", "up", "phi", "phip")]
        base[0] = base[0] - float(tr(t_end, "u"))
        base[3] = np.where((base[3] <= rest) | (base[3] < -omega0), -omega0, base[3])
        return tuple(base)

    return hist


SPREAD_TOL = 2e-4  # a run is settled when its last periods agree to SPREAD_TOL * T
N_PERIODS = 8  # ... the last N_PERIODS Poincare periods (intervals between sliding entries)
CHUNK = 20.0  # time units added per settling check


DECAY_CHECKS = 6  # a run still converging at settle_max: spread falling over these checks
DECAY_RATIO = 0.95  # ... by at most this factor per CHUNK on average
DECAY_SPREAD = 5e-3  # ... and already below this spread / T (near the cycle, not far off)


def _cycle_period(tr, settle: float) -> tuple[float, float, np.ndarray]:
    """(period, spread, section times) of the last N_PERIODS intervals of the run's Poincare
    section (:mod:`.coupled_section`: the break-aways if the last quarter of the settling
    window sticks, else the entries into sliding, else the upward crossings of phi' = 0)."""
    t = tr.t
    sticks = stuck_fraction(t, tr.mode, tr.law, t[-1] - 0.25 * min(settle, t[-1])) > 0
    times, _ = trajectory_section(tr, sticks)
    return (*section_period(times, N_PERIODS), times)


def _settle(integ, settle: float, settle_max: float, tol: float):
    """Advance until the Poincare period has converged: the last N_PERIODS intervals between
    crossings of the section (:func:`_cycle_period`) agree to ``tol`` T at two consecutive
    checks (``CHUNK`` apart), from ``settle`` up to ``settle_max`` time units. Returns
    (trajectory, period, spread, settled, simulated time, decay): ``decay`` is the mean
    factor per CHUNK by which the spread fell over the last DECAY_CHECKS checks when the run
    is still converging at ``settle_max`` (near a loss of stability the slowest multiplier
    -> 1 and the time to settle diverges), else nan; such a run counts as settled (a stable
    cycle) with its period known to about spread * decay / (1 - decay)."""
    t_end = settle
    prev = False
    spreads = []
    while True:
        integ.advance(t_end)
        tr = integ.trajectory()
        if not tr.bounded:
            return tr, math.nan, math.nan, False, t_end, math.nan
        T, spread, _ = _cycle_period(tr, settle)
        ok = bool(math.isfinite(T) and spread <= tol * T)
        spreads.append(spread)
        if ok and prev:
            return tr, T, spread, True, t_end, math.nan
        if t_end >= settle_max:
            last = np.array(spreads[-DECAY_CHECKS:])
            if last.size == DECAY_CHECKS and np.all(np.isfinite(last)) and last[0] > 0:
                r = float((last[-1] / last[0]) ** (1.0 / (DECAY_CHECKS - 1)))
                if r < DECAY_RATIO and np.all(np.diff(last) < 0) and spread < DECAY_SPREAD * T:
                    return tr, T, spread, True, t_end, r
            return tr, T, spread, False, t_end, math.nan
        prev = ok
        t_end = min(t_end + CHUNK, settle_max)


def _failed(omega0: float, reason: str, simulated: float, speed: float = math.nan,
            frac: float = math.nan) -> CoupledPoint:
    return CoupledPoint(omega0, math.nan, False, False, math.nan, speed, frac, math.nan,
                        reason=reason, simulated=simulated)


def _settle_text(settled: bool, t_sim: float, spread: float, decay: float) -> str:
    if settled and not math.isfinite(decay):
        return ""
    if settled:
        return (f"still converging at {t_sim:g} time units (spread {spread:.3g}, falling by "
                f"{decay:.3f} per {CHUNK:g})")
    return (f"not settled in {t_sim:g} time units (period spread {spread:.3g} over the last "
            f"{N_PERIODS} periods)")


def _point(p, opts: CoupledOptions, hist, settle: float, m,
           settle_max: float | None = None, tol: float = SPREAD_TOL):
    """One settled run of the law's dimensionless parameters ``p``: (trajectory or None,
    CoupledPoint). A cycle that sticks has no Floquet multipliers here (nan: the variational
    route has no saltation through stick; the shooting corrector computes them); it is
    stable when settled (a settled simulation follows attractors only)."""
    integ = CoupledIntegrator(p, opts, hist, record_stride=1, span=3.0 * p.tau_n0 + 1.0)
    try:
        tr, T, spread, settled, t_sim, decay = _settle(integ, settle,
                                                       settle_max or 4.0 * settle, tol)
    except IntegrationError as exc:  # Zeno or no root of (10): no cycle followed here
        return None, _failed(p.omega0, f"IntegrationError: {exc}", integ.t)
    if not tr.bounded:
        return tr, _failed(p.omega0, "unbounded", t_sim)
    t = tr.t
    t_from = t[-1] - 0.25 * min(settle, t[-1])
    frac = stuck_fraction(t, tr.mode, tr.law, t_from)
    speed = float((p.omega0 + tr.y[t >= t_from, 3]).min())
    text = _settle_text(settled, t_sim, spread, decay)
    if frac > 0:  # the stuck fraction over the last whole periods of the section
        times = _cycle_period(tr, settle)[2]
        if times.size >= 2:
            frac = stuck_fraction(t, tr.mode, tr.law, times[-min(N_PERIODS, times.size - 1)
                                                            - 1], times[-1])
        return tr, CoupledPoint(p.omega0, float(T), settled, settled, math.nan, speed, frac,
                                float(spread), [], text, simulated=t_sim, decay=decay)
    try:
        res = coupled_floquet(orbit_from_trajectory(tr), m=m)
    except (ParameterError, ValueError, RuntimeError) as exc:
        return tr, _failed(p.omega0, f"{type(exc).__name__}: {exc}", t_sim, speed, frac)
    mu = res.multipliers
    mx = float(res.diagnostics.get("max_nontrivial_modulus", math.nan))
    return tr, CoupledPoint(p.omega0, float(T), settled, bool(settled and mx < 1.0), mx, speed,
                            frac, float(spread),
                            [[float(z.real), float(z.imag)] for z in mu[:5]], text,
                            simulated=t_sim, decay=decay)


def extrapolated_crossings(points) -> list:
    """Where the largest multiplier modulus of the stable points, extrapolated linearly
    from the last three at each end of the followed branch, reaches 1 (within four
    steps beyond the end point): an estimate of the real loss of stability (a multiplier
    leaving the unit circle), which a settled simulation cannot follow past."""
    good = [q for q in points if q.stable and math.isfinite(q.max_multiplier)
            and not math.isfinite(q.measures["decay"])]  # fully settled: accurate multipliers
    out = []
    for side, end in ((-1, good[:3]), (1, good[-3:])):
        if len(end) < 3 or (side == 1 and len(good) < 4 and out):
            continue
        w = np.array([q.value for q in end])
        mu = np.array([q.max_multiplier for q in end])
        a, b = np.polyfit(w, mu, 1)
        if a == 0:
            continue
        wc = (1.0 - b) / a
        edge = w[0] if side < 0 else w[-1]
        span = 4.0 * np.abs(np.diff(w)).max()
        if abs(wc - edge) <= span and (wc - edge) * (edge - w.mean()) >= 0:
            out.append({"omega0": float(wc), "from": [float(x) for x in w],
                        "max_multiplier": [float(x) for x in mu]})
    return out


class SettledOrbit(PointType):
    """Point type: the coupled cycle as the end of a settled simulation (no Jacobian)."""

    arclength = False
    parameter = "omega0"
    orbit = "coupled cycle"

    def __init__(self, base, opts: CoupledOptions, settle: float,
                 settle_max: float, tol: float, m: int | None):
        self.p0, self.opts = base, opts
        self.law = law_of(base)
        self.sticks = False  # whether the start cycle sticks (set by first)
        self.settle, self.settle_max, self.tol, self.m = settle, settle_max, tol, m
        self.base = {k: v for k, v in base.to_dict().items() if k != "omega0"}
        self.method = (f"settled simulation (the last {N_PERIODS} Poincare periods agree to "
                       f"{tol:g} T, {settle:g}-{settle_max:g} time units; law "
                       f"{self.law.name}), multipliers by coupled_floquet along the recorded "
                       "orbit (none for a cycle that sticks)")

    def weights(self, X) -> np.ndarray:
        return np.ones(X.size)

    def point(self, tr, cp: CoupledPoint, how: str, step: float) -> Solution:
        mu = np.array([complex(a, b) for a, b in cp.multipliers], dtype=complex)
        pt = Point(self.orbit, "omega0", cp.omega0, {**self.base, "omega0": cp.omega0},
                   cp.period, cp.stable, cp.max_multiplier,
                   crossing_kind(complex(mu[0])) if mu.size else "", cp.multipliers, [],
                   self.method, how, step=step,
                   measures={"min_bit_speed": cp.min_bit_speed,
                             "stick_fraction": cp.stick_fraction,
                             "period_spread": cp.period_spread, "settled": cp.settled,
                             "simulated": cp.simulated, "decay": cp.decay,
                             "reason": cp.reason})
        return Solution(np.array([cp.omega0]), None, np.zeros((0, 1)), pt, mu, keep=tr)

    def first(self, first_settle: float, history=None) -> Solution:
        tr, cp = _point(self.p0, self.opts, history, first_settle, self.m,
                        max(self.settle_max, first_settle), self.tol)
        if tr is None or not cp.settled:
            raise RuntimeError(f"no start cycle at the preset's omega0: {cp.reason}")
        self.sticks = cp.stick_fraction > 0
        return self.point(tr, cp, "start: settled simulation", 0.0)

    def correct_at(self, sol: Solution, p: float) -> Solution:
        q = replace(self.p0, omega0=float(p))
        hist = _window_history(sol.keep, 3.0 * q.tau_n0 + 1.0, q.omega0)
        tr, cp = _point(q, self.opts, hist, self.settle, self.m, self.settle_max, self.tol)
        if (cp.stick_fraction > 0) != self.sticks:  # another kind of cycle: the leg ends
            raise Failure(f"sticks (stuck {cp.stick_fraction:.3g} of the time; the start "
                          "cycle does not)" if not self.sticks else
                          "stops sticking (the start cycle sticks)")
        if not cp.settled:
            raise Failure(cp.reason or "no cycle")
        return self.point(tr, cp, "natural step (settled simulation)",
                          abs(p - float(sol.X[-1])))


def continue_coupled(preset: str = "anti-resonance", omega_min: float = 0.8,
                     omega_max: float = 3.0, dw: float = 0.1, dw_min: float = 0.0125,
                     settle: float = 40.0, first_settle: float = 200.0, h: float | None = None,
                     m: int | None = None, direction: int = 0, progress: bool = False,
                     settle_max: float = 400.0, tol: float = SPREAD_TOL,
                     history=None) -> Branch:
    """Follow the preset's cycle from its omega0 up to ``omega_max`` and down to
    ``omega_min`` (``direction`` 0: both, +1: up, -1: down) by natural steps ``dw`` (halved
    down to ``dw_min`` where a run does not settle). Each point simulates at least
    ``settle`` time units and then until its Poincare period has converged to ``tol`` T
    (:func:`_settle`), at most ``settle_max``; the first from ``history`` (None: the law's
    default; :func:`~fmu_drill.physics.laws.base.rest_history`: the bit at rest), the others
    from the previous point's last window."""
    t0 = time.perf_counter()
    base = as_dimensionless(load_preset(preset))
    lo = check_positive("omega-min", omega_min)
    hi = check_positive("omega-max", omega_max)
    if not hi > lo:
        raise ParameterError("omega range", f"[{lo:g}, {hi:g}]", "a non-empty increasing range")
    if not lo <= base.omega0 <= hi:
        raise ParameterError("omega range", f"[{lo:g}, {hi:g}]",
                             f"a range containing the preset's omega0 = {base.omega0:g}")
    dw = check_range("dw", dw, 1e-4, 1.0)
    settle = check_positive("settle", settle)
    settle_max = check_range("settle-max", settle_max, settle, 1e5)
    tol = check_range("tol", tol, 1e-8, 0.1)
    pt = SettledOrbit(base, CoupledOptions(h=h), settle, settle_max, tol, m)
    first = core.State(pt.first(first_settle, history), np.ones(1))
    rules = core.StepRules(ds=dw, ds_min=dw_min, ds_max=dw, grow=1.0, shrink=1.0,
                           max_points=10000)
    br = core.continue_curve(pt, first, rules, 0.0, (lo, hi),
                             (1, -1) if direction == 0 else (int(direction),),
                             progress=progress,
                             settings={"settle": settle, "settle_max": settle_max, "tol": tol,
                                       "dw": dw, "dw_min": dw_min,
                                       "first_settle": first_settle, "preset": preset})
    br.timings = {"total_s": time.perf_counter() - t0, "runs": len(br.points),
                  "simulated": float(np.nansum(br.values("simulated")))}
    return br


def settled_summary(br: Branch, omega_ref: float) -> dict:
    """Where the settled runs stop (nearest ``omega_ref``): the loss of stability, the start
    of stick (the start cycle does not stick) or its end (the start cycle sticks) lies
    between the last settled point and the first run that did not settle or changed kind
    (midpoint); the extrapolated crossings of the largest multiplier."""
    ends = [e for e in br.ends if e.failed_at is not None]
    mids = {e.direction: 0.5 * (e.value + e.failed_at) for e in ends}
    sticks = [0.5 * (e.value + e.failed_at) for e in ends if "sticks" in e.reason]
    stops = [0.5 * (e.value + e.failed_at) for e in ends if "stops sticking" in e.reason]
    loss = [q.location["bracket"] for q in br.stability_changes()]
    cands = [0.5 * (a + b) for a, b in loss] + [v for v in mids.values()
                                                 if v not in sticks and v not in stops]

    def nearest(v):
        return min(v, key=lambda w: abs(w - omega_ref)) if v else None

    return {"loses_stability": nearest(cands), "starts_to_stick": nearest(sticks),
            "stops_sticking": nearest(stops),
            "multiplier_crossing": extrapolated_crossings(br.points),
            "end_reason": br.end_reason, "n_points": len(br.points)}
