"""Continuation in omega0 of a coupled-model cycle (the anti-resonance cycle of the preset).

Method (honest name): natural-parameter continuation, each point corrected by a *settled
simulation* of the full coupled model (8)-(11) (state-dependent delay, stick, lift-off,
events: :class:`~fmu_drill.numerics.coupled_integrator.CoupledIntegrator`), not by Newton
shooting: a point's run starts from the previous point's last delay window (its history,
shifted in time) and goes on until its Poincare period (the intervals between entries into
sliding) has converged: the last ``N_PERIODS`` agree to ``tol`` T at two checks ``CHUNK``
apart, after at least ``settle`` and at most ``settle_max`` time units (:func:`_settle`).
A run still converging at ``settle_max`` (the spread falling steadily, already below
``DECAY_SPREAD`` T) counts as settled: near a loss of stability the slowest multiplier
tends to 1 and the time to settle diverges. Its Floquet multipliers come from the
Jacobians along the recorded orbit (:func:`.coupled_floquet.coupled_floquet`, the
variational DDE with saltation); on a run that is still converging they are accurate to
about 1e-2 only. Optional secant predictor on the history (``secant``; off by default, it
threw runs into the coexisting stuck regime). Step control: halve the step when a run
does not settle or changes regime; stop at ``dw_min``.

This is the check of the shooting method (:mod:`.coupled_shooting`, the default of
``fmu-drill continuation --model coupled``; this one is ``--corrector simulation``): Newton
shooting on the period map follows the branch through its loss of stability and locates the
points; a settled simulation follows only stable cycles, and near a loss of stability (the
slowest multiplier -> 1) its time to settle diverges. It also cannot tell the end of a
branch from a jump to a coexisting attractor: its lower end on the anti-resonance preset
(~1.381, runs falling into stick-slip) lies above the true end of the cycle found by
shooting (1.3719, where the entry into sliding reaches F = lambda).

Reported along the branch: omega0, period, the largest non-trivial multiplier modulus,
stability, the minimum bit speed omega0 + phi' over the cycle, the stick fraction;
``loses_stability`` and ``starts_to_stick`` are the omega0 (midpoints of two points,
nearest the preset's omega0) where stability changes (a multiplier modulus above 1 or a
run that does not settle) and where stick appears; ``multiplier_crossing`` is where the
largest modulus of the fully settled points, extrapolated linearly from the last three at
an end, reaches 1 (if within four steps).
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import asdict, dataclass, field, replace

import numpy as np

from fmu_drill.errors import ParameterError, check_positive, check_range
from fmu_drill.numerics.coupled_integrator import (
    CoupledIntegrator,
    CoupledOptions,
    IntegrationError,
)
from fmu_drill.physics.coupled import STUCK_MODES, DimParams, as_dimensionless, load_preset

from .continuation import jsonable
from .coupled_floquet import coupled_floquet, measure_period, orbit_from_trajectory


@dataclass
class CoupledPoint:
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


@dataclass
class CoupledBranch:
    preset: str
    params: dict
    points: list
    loses_stability: float | None = None
    starts_to_stick: float | None = None
    end_reason: str = ""
    method: str = ("natural-parameter continuation in omega0, secant predictor on the history,"
                   " settled-simulation corrector, coupled Floquet multipliers")
    timings: dict = field(default_factory=dict)
    multiplier_crossing: list = field(default_factory=list)
    settings: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        return {"preset": self.preset, "params": self.params, "method": self.method,
                "loses_stability": self.loses_stability, "starts_to_stick": self.starts_to_stick,
                "multiplier_crossing": self.multiplier_crossing, "settings": self.settings,
                "end_reason": self.end_reason, "timings": self.timings,
                "n_points": len(self.points), "branch": [asdict(p) for p in self.points]}

    def to_json(self) -> str:
        return json.dumps(jsonable(self.to_dict()), allow_nan=False)

    def plot(self, path) -> None:
        from fmu_drill.plotting.continuation import plot_coupled_branch

        d = {k: [getattr(p, k) for p in self.points]
             for k in ("omega0", "period", "max_multiplier", "min_bit_speed", "stable")}
        d.update(loses_stability=self.loses_stability, starts_to_stick=self.starts_to_stick,
                 title=f"coupled cycle of the preset {self.preset} continued in omega0 "
                       f"(n={self.params['n']}, psi={self.params['psi']:g}, "
                       f"lambda={self.params['lambda_']:g}, beta={self.params['beta']:g}, "
                       f"v0={self.params['v0']:g})")
        plot_coupled_branch(d, path)


def _window_history(tr, span: float, delta=None, scale: float = 0.0):
    """s -> (u, u', phi, phi') on [-span, 0] from the end of ``tr`` (plus ``scale`` times the
    secant correction ``delta``, a callable of the same form)."""
    t_end = float(tr.t[-1])

    def hist(s):
        s = np.asarray(s, dtype=float)
        x = t_end + s
        base = [tr(x, k) for k in ("u", "up", "phi", "phip")]
        base[0] = base[0] - float(tr(t_end, "u"))  # depth translation: u(0) = 0
        if delta is not None and scale:
            d = delta(s)
            base = [b + scale * dk for b, dk in zip(base, d, strict=True)]
        return tuple(base)

    return hist


SPREAD_TOL = 2e-4  # a run is settled when its last periods agree to SPREAD_TOL * T
N_PERIODS = 8  # ... the last N_PERIODS Poincare periods (intervals between sliding entries)
CHUNK = 20.0  # time units added per settling check


DECAY_CHECKS = 6  # a run still converging at settle_max: spread falling over these checks
DECAY_RATIO = 0.95  # ... by at most this factor per CHUNK on average
DECAY_SPREAD = 5e-3  # ... and already below this spread / T (near the cycle, not far off)


def _settle(integ, settle: float, settle_max: float, tol: float):
    """Advance until the Poincare period has converged: the last N_PERIODS intervals between
    entries into sliding agree to ``tol`` T at two consecutive checks (``CHUNK`` apart), from
    ``settle`` up to ``settle_max`` time units. Returns (trajectory, period, spread, settled,
    simulated time, decay): ``decay`` is the mean factor per CHUNK by which the spread fell
    over the last DECAY_CHECKS checks when the run is still converging at ``settle_max``
    (near a loss of stability the slowest multiplier -> 1 and the time to settle diverges),
    else nan; such a run counts as settled (a stable cycle) with its period known to about
    spread * decay / (1 - decay)."""
    t_end = settle
    prev = False
    spreads = []
    while True:
        integ.advance(t_end)
        tr = integ.trajectory()
        if not tr.bounded:
            return tr, math.nan, math.nan, False, t_end
        T, spread = math.nan, math.nan
        try:
            T, spread = measure_period(orbit_from_trajectory(tr), N_PERIODS)
        except (ParameterError, ValueError):
            pass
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


def _point(p: DimParams, opts: CoupledOptions, hist, settle: float, m,
           settle_max: float | None = None, tol: float = SPREAD_TOL):
    integ = CoupledIntegrator(p, opts, hist, record_stride=1, span=3.0 * p.tau_n0 + 1.0)
    try:
        tr, T_s, spread_s, settled_s, t_sim, decay = _settle(integ, settle,
                                                              settle_max or 4.0 * settle, tol)
    except IntegrationError as exc:  # Zeno or no root of (10): no cycle followed here
        return None, CoupledPoint(p.omega0, math.nan, False, False, math.nan, math.nan,
                                  math.nan, math.nan, reason=f"IntegrationError: {exc}",
                                  simulated=integ.t)
    if not tr.bounded:
        return tr, CoupledPoint(p.omega0, math.nan, False, False, math.nan, math.nan,
                                math.nan, math.nan, reason="unbounded", simulated=t_sim)
    t = tr.t
    last = t >= t[-1] - 0.25 * min(settle, t[-1])
    stuck = np.isin(tr.mode[:-1], STUCK_MODES) & last[:-1]
    dt = np.diff(t)
    frac = float(dt[stuck].sum() / dt[last[:-1]].sum())
    speed = float((p.omega0 + tr.y[last, 3]).min())
    if frac > 0:
        return tr, CoupledPoint(p.omega0, math.nan, False, False, math.nan, speed, frac,
                                math.nan, reason="sticks (stick events: Floquet not written)",
                                simulated=t_sim)
    try:
        orb = orbit_from_trajectory(tr)
        res = coupled_floquet(orb, m=m)
    except (ParameterError, ValueError, RuntimeError) as exc:
        return tr, CoupledPoint(p.omega0, math.nan, False, False, math.nan, speed, frac,
                                math.nan, reason=f"{type(exc).__name__}: {exc}",
                                simulated=t_sim)
    mu = res.multipliers
    d = res.diagnostics
    mx = float(d.get("max_nontrivial_modulus", math.nan))
    T, spread, settled = T_s, spread_s, settled_s
    return tr, CoupledPoint(p.omega0, float(T), settled, bool(settled and mx < 1.0), mx, speed,
                            frac, float(spread),
                            [[float(z.real), float(z.imag)] for z in mu[:5]],
                            "" if settled and not math.isfinite(decay) else
                            f"still converging at {t_sim:g} time units (spread {spread:.3g}, "
                            f"falling by {decay:.3f} per {CHUNK:g})" if settled else
                            f"not settled in {t_sim:g} time units (period "
                            f"spread {spread:.3g} over the last {N_PERIODS} periods)",
                            simulated=t_sim, decay=decay)


def continue_coupled(preset: str = "anti-resonance", omega_min: float = 0.8,
                     omega_max: float = 3.0, dw: float = 0.1, dw_min: float = 0.0125,
                     settle: float = 40.0, first_settle: float = 200.0, h: float | None = None,
                     m: int | None = None, direction: int = 0, progress: bool = False,
                     settle_max: float = 400.0, tol: float = SPREAD_TOL,
                     secant: bool = False) -> CoupledBranch:
    """Follow the preset's cycle from its omega0 up to ``omega_max`` and down to
    ``omega_min`` (``direction`` 0: both, +1: up, -1: down). Each point simulates at least
    ``settle`` time units and then until its Poincare period has converged to ``tol`` T
    (:func:`_settle`), at most ``settle_max``. ``secant``: start each run from the last
    cycle plus the secant of the last two (off by default: measured, it threw 6 of 12 runs
    into the coexisting stuck regime, each then retried from the last cycle)."""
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
    opts = CoupledOptions(h=h)
    tr0, p0 = _point(base, opts, None, first_settle, m, max(settle_max, first_settle), tol)
    if tr0 is None:
        raise RuntimeError(f"no start cycle at the preset's omega0: {p0.reason}")
    dirs = (1, -1) if direction == 0 else (int(direction),)
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(desc="coupled continuation", unit="pt", leave=False)
    legs = []
    reasons = []
    for sgn in dirs:
        pts, tr, w, step = [p0], tr0, base.omega0, dw
        prev_tr = None
        last_step = step
        while True:
            w_new = w + sgn * step
            if not lo - 1e-12 <= w_new <= hi + 1e-12:
                reasons.append(f"reached omega0 = {w:.4g} (range end)")
                break
            p = replace(base, omega0=float(w_new))
            span = 3.0 * p.tau_n0 + 1.0
            delta = None
            if secant and prev_tr is not None:  # secant: last window minus the one before
                a = _window_history(tr, span)
                b = _window_history(prev_tr, span)

                def delta(s, a=a, b=b):
                    return tuple(x - y for x, y in zip(a(s), b(s), strict=True))
            hist = _window_history(tr, span, delta,
                                   step / last_step if delta is not None else 0.0)
            tr_n, pt = _point(p, opts, hist, settle, m, settle_max, tol)
            if not pt.settled and delta is not None:
                # the secant start may fall into another attractor's basin (a coexisting
                # stick-slip regime): retry from the last cycle itself
                tr_r, pt_r = _point(p, opts, _window_history(tr, span), settle, m, settle_max,
                                    tol)
                if pt_r.settled:
                    tr_n, pt = tr_r, pt_r
                    pt.reason = "secant start failed; settled from the last cycle"
            if bar is not None:
                bar.update(1)
            if not pt.settled and step / 2 >= dw_min:
                step /= 2  # refine towards the change
                continue
            pts.append(pt)
            if not pt.settled:
                reasons.append(f"stopped at omega0 = {w_new:.4g}: {pt.reason or 'no cycle'}")
                break
            prev_tr, tr, w, last_step = tr, tr_n, w_new, step
        legs.append(pts)
    if bar is not None:
        bar.close()
    down = legs[1][1:][::-1] if len(legs) > 1 else []
    points = down + legs[0] if dirs[0] == 1 else legs[0][::-1]
    br = CoupledBranch(preset, base.to_dict(), points, end_reason="; ".join(reasons))
    br.loses_stability = _first_change(points, base.omega0, lambda q: q.stable)
    br.starts_to_stick = _first_change(points, base.omega0, lambda q: q.stick_fraction == 0)
    br.multiplier_crossing = _extrapolated_crossings(points)
    br.timings = {"total_s": time.perf_counter() - t0, "runs": len(points),
                  "simulated": float(np.nansum([q.simulated for q in points]))}
    br.settings = {"settle": settle, "settle_max": settle_max, "tol": tol, "dw": dw,
                   "dw_min": dw_min, "first_settle": first_settle}
    return br


def _extrapolated_crossings(points) -> list:
    """Where the largest multiplier modulus of the stable points, extrapolated linearly
    from the last three at each end of the followed branch, reaches 1 (within four
    steps beyond the end point): an estimate of the real loss of stability (a multiplier
    leaving the unit circle), which a settled simulation cannot follow past."""
    good = [q for q in points if q.stable and math.isfinite(q.max_multiplier)
            and not math.isfinite(q.decay)]  # fully settled: accurate multipliers
    out = []
    for side, end in ((-1, good[:3]), (1, good[-3:])):
        if len(end) < 3 or (side == 1 and len(good) < 4 and out):
            continue
        w = np.array([q.omega0 for q in end])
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


def _first_change(points, w0: float, ok) -> float | None:
    """Midpoint between the last point with ok() and the first without, nearest to w0."""
    best = None
    for a, b in zip(points[:-1], points[1:], strict=True):
        if ok(a) != ok(b):
            mid = 0.5 * (a.omega0 + b.omega0)
            if best is None or abs(mid - w0) < abs(best - w0):
                best = mid
    return best
