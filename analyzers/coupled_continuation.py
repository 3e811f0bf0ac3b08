"""Continuation in omega0 of a coupled-model cycle (the anti-resonance cycle of the preset).

Method (honest name): natural-parameter continuation with a secant predictor, each point
corrected by a *settled simulation* of the full coupled model (8)-(11) (state-dependent
delay, stick, lift-off, events: :class:`~fmu_drill.numerics.coupled_integrator.
CoupledIntegrator`), not by a Newton shooting: a point's run starts from the previous
point's last delay window (its history, shifted in time), integrates ``settle`` time units
and keeps the last period. Its Floquet multipliers come from the Jacobians along the
recorded orbit (:func:`.coupled_floquet.coupled_floquet`, the variational DDE with
saltation). The secant predictor is applied to the history: the difference of the last two
settled windows, scaled to the next step, is added to the start history (a better start,
fewer periods to settle). Step control: halve the step when a run does not settle (period
spread > ``spread_tol`` T) or changes regime; stop at ``dw_min``.

Why not Newton shooting: the state of the coupled model is a history of (u, phi) over a
state-dependent window plus the rock surface and the stick/lift-off bookkeeping; setting an
integrator to an arbitrary unknown vector of that history (the shooting unknowns) and
differentiating the period map through stick events needs jump maps that are not written
(coupled_floquet refuses stick and lift-off events). A settled simulation follows only
stable cycles: where the cycle loses stability the runs stop settling (or move to another
regime), and that omega0 is reported as where it loses stability.

Reported along the branch: omega0, period, the largest non-trivial multiplier modulus,
stability, the minimum bit speed omega0 + phi' over the cycle (the cycle starts to stick
where it reaches 0), the stick fraction; ``loses_stability`` and ``starts_to_stick`` are
the first omega0 (in the direction of the continuation) where the multiplier leaves the
unit circle / the run stops settling, and where stick appears, each bracketed by two
points.
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import asdict, dataclass, field, replace

import numpy as np

from fmu_drill.errors import ParameterError, check_positive, check_range
from fmu_drill.numerics.coupled_integrator import CoupledIntegrator, CoupledOptions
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

    def to_dict(self) -> dict:
        return {"preset": self.preset, "params": self.params, "method": self.method,
                "loses_stability": self.loses_stability, "starts_to_stick": self.starts_to_stick,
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


SPREAD_TOL = 2e-3  # a run is settled when its last periods agree to SPREAD_TOL * T


def _point(p: DimParams, opts: CoupledOptions, hist, settle: float, m):
    integ = CoupledIntegrator(p, opts, hist, record_stride=1, span=3.0 * p.tau_n0 + 1.0)
    integ.advance(settle)
    tr = integ.trajectory()
    if not tr.bounded:
        return tr, CoupledPoint(p.omega0, math.nan, False, False, math.nan, math.nan,
                                math.nan, math.nan, reason="unbounded")
    t = tr.t
    last = t >= t[-1] - 0.25 * settle
    stuck = np.isin(tr.mode[:-1], STUCK_MODES) & last[:-1]
    dt = np.diff(t)
    frac = float(dt[stuck].sum() / dt[last[:-1]].sum())
    speed = float((p.omega0 + tr.y[last, 3]).min())
    if frac > 0:
        return tr, CoupledPoint(p.omega0, math.nan, False, False, math.nan, speed, frac,
                                math.nan, reason="sticks (stick events: Floquet not written)")
    try:
        orb = orbit_from_trajectory(tr)
        T, spread = measure_period(orb)
        res = coupled_floquet(orb, m=m)
    except (ParameterError, ValueError, RuntimeError) as exc:
        return tr, CoupledPoint(p.omega0, math.nan, False, False, math.nan, speed, frac,
                                math.nan, reason=f"{type(exc).__name__}: {exc}")
    mu = res.multipliers
    d = res.diagnostics
    mx = float(d.get("max_nontrivial_modulus", math.nan))
    settled = bool(math.isfinite(T) and spread <= SPREAD_TOL * T)
    return tr, CoupledPoint(p.omega0, float(T), settled, bool(settled and mx < 1.0), mx, speed,
                            frac, float(spread),
                            [[float(z.real), float(z.imag)] for z in mu[:5]],
                            "" if settled else f"not settled (period spread {spread:.3g})")


def continue_coupled(preset: str = "anti-resonance", omega_min: float = 0.8,
                     omega_max: float = 3.0, dw: float = 0.1, dw_min: float = 0.0125,
                     settle: float = 150.0, first_settle: float = 300.0, h: float | None = None,
                     m: int | None = None, direction: int = 0, progress: bool = False
                     ) -> CoupledBranch:
    """Follow the preset's cycle from its omega0 up to ``omega_max`` and down to
    ``omega_min`` (``direction`` 0: both, +1: up, -1: down)."""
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
    opts = CoupledOptions(h=h)
    tr0, p0 = _point(base, opts, None, first_settle, m)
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
        while True:
            w_new = w + sgn * step
            if not lo - 1e-12 <= w_new <= hi + 1e-12:
                reasons.append(f"reached omega0 = {w:.4g} (range end)")
                break
            p = replace(base, omega0=float(w_new))
            span = 3.0 * p.tau_n0 + 1.0
            delta = None
            if prev_tr is not None:  # secant on the history: last window minus the one before
                a = _window_history(tr, span)
                b = _window_history(prev_tr, span)

                def delta(s, a=a, b=b):
                    return tuple(x - y for x, y in zip(a(s), b(s), strict=True))
            hist = _window_history(tr, span, delta, 1.0 if delta is not None else 0.0)
            tr_n, pt = _point(p, opts, hist, settle, m)
            if bar is not None:
                bar.update(1)
            if not pt.settled and step / 2 >= dw_min:
                step /= 2  # refine towards the change
                continue
            pts.append(pt)
            if not pt.settled:
                reasons.append(f"stopped at omega0 = {w_new:.4g}: {pt.reason or 'no cycle'}")
                break
            prev_tr, tr, w = tr, tr_n, w_new
        legs.append(pts)
    if bar is not None:
        bar.close()
    down = legs[1][1:][::-1] if len(legs) > 1 else []
    points = down + legs[0] if dirs[0] == 1 else legs[0][::-1]
    br = CoupledBranch(preset, base.to_dict(), points, end_reason="; ".join(reasons))
    br.loses_stability = _first_change(points, base.omega0, lambda q: q.stable)
    br.starts_to_stick = _first_change(points, base.omega0, lambda q: q.stick_fraction == 0)
    br.timings = {"total_s": time.perf_counter() - t0, "runs": len(points)}
    return br


def _first_change(points, w0: float, ok) -> float | None:
    """Midpoint between the last point with ok() and the first without, nearest to w0."""
    best = None
    for a, b in zip(points[:-1], points[1:], strict=True):
        if ok(a) != ok(b):
            mid = 0.5 * (a.omega0 + b.omega0)
            if best is None or abs(mid - w0) < abs(best - w0):
                best = mid
    return best
