"""Drilling metrics of a coupled trajectory (MODEL.md section 7) and the regime label.

All metrics are taken over the settled window [t_settle, t_end] (default: the second half).
Dimensionless units (MODEL.md section 2) unless SI parameters are given: angular frequencies
in units of the torsional natural frequency sqrt(C/I) (so 1 = natural frequency), ROP in
units of L*/t* (steady value v0), torques over T0 and weights over W0.

Fundamental frequencies come from the signal's period (the first autocorrelation peak of
nearly full height, refined on its highest clean multiple), not from the largest FFT peak: in
anti-resonance the axial velocity is a train of short lunges whose harmonics are about as
strong as the fundamental (MODEL.md section 2).

Regime label (criteria, checked in this order, on the settled window):

* ``unbounded``: the integration left the bound (or produced non-finite values);
* ``bit-bouncing``: off bottom (d <= 0) a fraction >= 1e-3 of the time, and at least as
  long as stuck (bouncing dominates; ``regime_detail`` says whether the bit also sticks);
* ``stick-slip``: the bit is stuck (Phi' = 0) a fraction >= 1e-3 of the time;
* ``equilibrium``: SSI < 1e-3 and the axial velocity varies by less than 1e-3 v0;
* ``anti-resonance``: SSI < 0.25 (small oscillation of phi' about steady rotation), both
  velocities share one fundamental frequency (relative difference < 2 %) and it lies above
  the torsional natural frequency;
* ``torsional-oscillation``: any other oscillation without stick or lift-off (e.g. a large
  torsional oscillation near the natural frequency that does not reach Phi' = 0; the scan
  of MODEL.md section 2 found it).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from ..physics.coupled import SIParams
from ..physics.laws import law_of

STICK_MIN = 1e-3
BOUNCE_MIN = 1e-3
SSI_EQ = 1e-3
SSI_AR = 0.25
FREQ_MATCH = 0.02


@dataclass
class CoupledMetrics:
    """Metrics over the settled window (units: see the module docstring)."""

    regime: str
    regime_detail: str
    ssi: float  # (max - min)/(2 mean) of the bit angular velocity
    stick_fraction: float
    bounce_fraction: float
    rop: float  # mean axial velocity (v0 + <u'>), units L*/t* (SI: m/s)
    rop_ratio: float  # rop / steady rop
    mse: float  # mechanical specific energy (SI: Pa; dimensionless: torque part over eps)
    mse_ratio: float  # mse / steady mse
    torque_min: float  # torque on bit / T0 (SI: N m)
    torque_max: float
    wob_min: float  # weight on bit / W0 (SI: N)
    wob_max: float
    freq_axial: float  # fundamental angular frequency of u' (1 = torsional natural)
    freq_torsional: float  # same for phi'
    period_axial: float
    period_torsional: float
    freq_axial_peak: float  # largest FFT peak of u' (for comparison only)
    freq_torsional_peak: float
    freq_axial_lunges: float  # 2 pi x lunges per unit time: the bit's fast axial motion
    # (upward crossings of U' through its mean V0; in stick-slip it is much faster than the
    # torsion while freq_axial, the fundamental, follows the slow stick-slip cycle)
    omega_bit_mean: float
    omega_bit_min: float
    omega_bit_max: float
    t_settle: float
    t_end: float
    bounded: bool
    units: str

    def to_dict(self) -> dict:
        return {k: (None if isinstance(v, float) and not math.isfinite(v) else v)
                for k, v in asdict(self).items()}


def fundamental_period(x: np.ndarray, dt: float, rel_amp: float = 1e-6) -> float:
    """Fundamental period of a uniformly sampled signal (nan if it does not oscillate).

    The normalized autocorrelation is computed by FFT; the fundamental lag is the first
    local maximum past the first zero crossing whose height is at least 0.8 of the highest
    such maximum (harmonic peaks in between are lower). It is then refined on the highest
    multiple m whose peak is still that high (parabolic interpolation), period = lag_m/m.
    """
    x = np.asarray(x, dtype=float)
    x = x - x.mean()
    scale = np.abs(x).max() if x.size else 0.0
    if x.size < 16 or scale <= rel_amp or not np.isfinite(scale):
        return math.nan
    n = x.size
    f = np.fft.rfft(x, 2 * n)
    ac = np.fft.irfft(f * np.conj(f))[:n]
    ac = ac / ac[0] / (1.0 - np.arange(n) / n)  # unbiased
    lim = int(0.75 * n)
    ac = ac[:lim]
    neg = np.nonzero(ac < 0)[0]
    if neg.size == 0:
        return math.nan
    z = neg[0]
    pk = np.nonzero((ac[1:-1] > ac[:-2]) & (ac[1:-1] >= ac[2:]))[0] + 1
    pk = pk[pk > z]
    if pk.size == 0:
        return math.nan
    top = ac[pk].max()
    if top < 0.3:
        return math.nan
    good = pk[ac[pk] >= 0.8 * top]
    L1 = _parabolic(ac, good[0])
    best = L1
    for m in range(int((lim - 2) / L1), 1, -1):
        j = int(round(m * L1))
        lo, hi = max(j - max(2, int(0.1 * L1)), 1), min(j + max(2, int(0.1 * L1)), lim - 2)
        if hi <= lo:
            continue
        k = lo + int(np.argmax(ac[lo:hi + 1]))
        if 0 < k < lim - 1 and ac[k] >= 0.8 * top and ac[k] >= ac[k - 1] and ac[k] >= ac[k + 1]:
            Lm = _parabolic(ac, k)
            if abs(Lm / m - L1) < 0.05 * L1:
                best = Lm / m
                break
    return float(best * dt)


def fft_peak(x: np.ndarray, dt: float) -> float:
    """Angular frequency of the largest FFT peak (mean removed, Hann window)."""
    x = np.asarray(x, dtype=float) - np.mean(x)
    if x.size < 16 or not np.any(x):
        return math.nan
    X = np.abs(np.fft.rfft(x * np.hanning(x.size)))
    k = int(np.argmax(X[1:])) + 1
    return 2 * math.pi * k / (x.size * dt)


def _parabolic(a, k):
    y0, y1, y2 = a[k - 1], a[k], a[k + 1]
    d = y0 - 2 * y1 + y2
    return k + (0.5 * (y0 - y2) / d if d != 0 else 0.0)


def _forces(tr, sel):
    """(Torque/T0, weight/W0, T0/C) on the nodes ``sel`` (the law's ``bit_forces``)."""
    p = tr.params
    law = law_of(p)
    P = law.param_vector(p, 0.1, 1e8, eps=tr.options.get("eps", 1e3))
    W0, T0 = law.kernel.bit_forces(0, 0.0, 0.0, 0.0, 0.0, 0.0, P)  # steady (mode 0: slip)
    args = [np.ascontiguousarray(a, dtype=float) for a in (
        tr.up[sel], tr.phip[sel], tr.D[sel], tr.phi[sel], tr.phi_top[sel], tr.w_in[sel])]
    mode = np.ascontiguousarray(tr.mode[sel], dtype=np.int64)
    W, T = forces_array(law, mode, *args, P)
    return T / T0, W / W0, T0


def forces_array(law, mode, up, phip, D, phi, phit, w_in, P):
    """The law's ``bit_forces`` at every sample (w_in per sample; P is not modified)."""
    fast = getattr(law.kernel, "bit_forces_array", None)
    if fast is not None:
        return fast(mode, up, phip, D, phi, phit, w_in, P)
    from ..physics.laws.base import P_WIN

    Q = P.copy()
    W = np.empty(mode.size)
    T = np.empty(mode.size)
    f = law.kernel.bit_forces
    for i in range(mode.size):
        Q[P_WIN] = w_in[i]
        W[i], T[i] = f(int(mode[i]), up[i], phip[i], D[i], phi[i], phit[i], Q)
    return W, T


def ssi(omega: np.ndarray) -> float:
    """Stick-slip index (max - min)/(2 mean) of the bit angular velocity (MODEL.md section 7)."""
    m = float(np.mean(omega))
    return float((np.max(omega) - np.min(omega)) / (2 * m)) if m > 0 else math.inf


def mse(mean_torque_power: float, mean_weight_power: float, area: float, rop: float) -> float:
    """Mechanical specific energy (<T Phi'> + <W U'>)/(A ROP) (MODEL.md section 7)."""
    return (mean_torque_power + mean_weight_power) / (area * rop) if rop > 0 else math.inf


def sampled_metrics(omega, rop, torque_bit, wob, stuck, off_bottom, torque_string,
                    a: float) -> dict:
    """MODEL.md section 7 from uniformly sampled SI series (a co-simulation record).

    ssi; stick_fraction, bounce_fraction: time fractions; rop [m/s] mean rate of penetration;
    mse [Pa] = (mean(T omega) + mean(W rop))/(pi a^2 mean rop); torque_range [N m].
    """
    mrop = float(np.mean(rop))
    return {"ssi": ssi(omega), "stick_fraction": float(np.mean(stuck)),
            "bounce_fraction": float(np.mean(off_bottom)), "rop": mrop,
            "mse": mse(float(np.mean(torque_bit * omega)), float(np.mean(wob * rop)),
                       math.pi * a * a, mrop),
            "omega_bit_mean": float(np.mean(omega)),
            "torque_range": float(np.max(torque_string) - np.min(torque_string))}


def coupled_metrics(tr, settle: float = 0.5, si: SIParams | None = None,
                    samples_per_unit: float | None = None) -> CoupledMetrics:
    """Metrics of a :class:`~fmu_drill.numerics.coupled_trajectory.CoupledTrajectory`."""
    p = tr.params
    law = law_of(p)
    t_end = float(tr.t[-1])
    # the settled part of the run, inside the kept window of a long run (exactly [t0 + settle
    # (t_end - t0), t_end] on a complete record)
    start = getattr(tr, "run_start", float(tr.t[0]))
    t0 = max(start + settle * (t_end - start), float(tr.t[0]))
    finite = bool(np.all(np.isfinite(tr.y)))
    bounded = tr.bounded and finite
    sel = tr.t >= t0
    stick = tr.mode_fraction(list(law.stuck_modes), t0)
    bounce = tr.mode_fraction(list(law.off_bottom_modes), t0)
    # uniform resampling of the velocities (dense output) for the frequencies and ranges
    if samples_per_unit is None:
        samples_per_unit = max(20.0, 20.0 * law.fast_rate(p) / (2 * math.pi))
    m = int(min(4e6, max(64, (t_end - t0) * samples_per_unit)))
    s = np.linspace(t0, t_end, m)
    ds = s[1] - s[0]
    up = tr(s, "up")
    phip = tr(s, "phip")
    om = p.omega0 + phip
    ombar = float(np.mean(om))
    ssi_ = ssi(om)
    # rate of penetration: exact mean of v0 + u' from the node values of u
    T = t_end - t0
    u0 = float(tr(np.array([t0]), "u")[0])
    rop = p.v0 + (float(tr.u[-1]) - u0) / T if T > 0 and p.v0 > 0 else math.nan
    Pa = fundamental_period(up, ds, 1e-9 * max(p.v0, 1.0))
    Pt = fundamental_period(phip, ds, 1e-9 * max(p.omega0, 1.0))
    # forces on the nodes, time-weighted means for the MSE
    Tq, W, T0c = _forces(tr, sel)
    w = np.zeros(sel.sum())
    tn = tr.t[sel]
    w[:-1] += 0.5 * np.diff(tn)
    w[1:] += 0.5 * np.diff(tn)
    om_nodes = p.omega0 + tr.phip[sel]
    # torque part of the MSE over eps: n <T/C/n (omega)> ... see docs/coupled-model.md
    work_t = float(np.sum(w * Tq * T0c * om_nodes) / max(w.sum(), 1e-300))
    mse_t = mse(work_t, 0.0, 2 * math.pi, rop)
    mse0_t = mse(T0c * p.omega0, 0.0, 2 * math.pi, p.v0)
    units = "dimensionless"
    mse_, mse0 = mse_t, mse0_t
    tq_scale = w_scale = 1.0
    rop_out = rop
    if si is not None:
        units = "SI"
        A = math.pi * si.a ** 2  # (the bit radius)
        rop_si = rop * si.L_star / si.t_star
        mean_tw = work_t * si.C / si.t_star  # <T Phi'> [W]
        mean_wv = float(np.sum(w * W * si.W0 * (p.v0 + tr.up[sel])) / max(w.sum(), 1e-300)
                        ) * si.L_star / si.t_star
        mse_ = mse(mean_tw, mean_wv, A, rop_si)
        mse0 = mse(si.T0 * si.Omega0, si.W0 * si.V0, A, si.V0)
        tq_scale, w_scale = si.T0, si.W0
        rop_out = rop_si
    vel = up + p.v0  # U' t*/L*: count its upward crossings of the steady value v0
    lunges = int(np.count_nonzero((vel[:-1] < p.v0) & (vel[1:] >= p.v0)))
    lunge_rate = 2 * math.pi * lunges / T if T > 0 else math.nan
    freq_a = 2 * math.pi / Pa if Pa == Pa else math.nan
    freq_t = 2 * math.pi / Pt if Pt == Pt else math.nan
    axial_rel = float(np.ptp(up)) / p.v0 if p.v0 > 0 else 0.0
    regime, detail = classify(bounded, stick, bounce, ssi_, axial_rel, freq_a, freq_t)
    return CoupledMetrics(
        regime=regime, regime_detail=detail, ssi=ssi_, stick_fraction=stick,
        bounce_fraction=bounce, rop=rop_out, rop_ratio=rop / p.v0 if p.v0 > 0 else math.nan,
        mse=mse_,
        mse_ratio=mse_ / mse0, torque_min=float(Tq.min()) * tq_scale,
        torque_max=float(Tq.max()) * tq_scale, wob_min=float(W.min()) * w_scale,
        wob_max=float(W.max()) * w_scale, freq_axial=freq_a, freq_torsional=freq_t,
        period_axial=Pa, period_torsional=Pt, freq_axial_peak=fft_peak(up, ds),
        freq_torsional_peak=fft_peak(phip, ds), freq_axial_lunges=lunge_rate,
        omega_bit_mean=ombar,
        omega_bit_min=float(om.min()), omega_bit_max=float(om.max()), t_settle=t0,
        t_end=t_end, bounded=bounded, units=units)


def classify(bounded: bool, stick: float, bounce: float, ssi: float, axial_rel: float,
             freq_a: float, freq_t: float) -> tuple[str, str]:
    """(regime, detail) from the settled-window measures (criteria in the module docstring)."""
    if not bounded or not math.isfinite(ssi):
        return "unbounded", "the solution left the bound"
    if bounce >= BOUNCE_MIN and bounce >= stick:
        extra = f", stuck {stick:.1%}" if stick >= STICK_MIN else ", no stick"
        return "bit-bouncing", f"off bottom {bounce:.1%} of the time{extra}"
    if stick >= STICK_MIN:
        extra = f", off bottom {bounce:.1%} of the time" if bounce >= BOUNCE_MIN else ""
        return "stick-slip", f"stuck {stick:.1%} of the time{extra}"
    if ssi < SSI_EQ and axial_rel < 1e-3:
        return "equilibrium", "steady drilling"
    same = (math.isfinite(freq_a) and math.isfinite(freq_t)
            and abs(freq_a - freq_t) < FREQ_MATCH * max(freq_a, freq_t))
    if ssi < SSI_AR and same and freq_t > 1.0:
        return "anti-resonance", (f"common frequency {freq_t:.4g} x natural, SSI {ssi:.3g}")
    return "torsional-oscillation", (f"no stick or lift-off; SSI {ssi:.3g}, frequencies axial "
                                     f"{freq_a:.4g}, torsional {freq_t:.4g}")
