"""Harmonic balance with K harmonics by the alternating frequency-time method (AFT).

Unknowns: the bias b and the complex harmonics W_1..W_K of w2(theta) = b + 2 Re sum_k W_k
e^{i k theta}, theta = omega t, and omega. The delay is exact in the frequency domain
(w2(t - tau) -> e^{-i k omega tau} W_k), so (27) gives w1's harmonics for k >= 1,

    W1_k = E_k W_k,   E_k = (e^{-i k omega tau} - 1) / (i k omega),                 (27_k)

and the constraint (34), I = mean(w1) + tau mean(w2) = 0, fixes the mean W1_0 = -tau b that
(27) leaves free (its k = 0 balance is 0 = 0: the continuum of cycles). The friction is
evaluated on N >= 4K samples of one period and transformed back (G_k = FFT of g(w1, w2)):

    R_0 = G_0 - tau b = 0,   R_k = (i k omega - E_k) W_k - G_k = 0   (k = 1..K)    (28_k)

with the phase fixed by Im W_1 = 0. Newton (scipy ``root``, Powell hybrid with the analytic
AFT Jacobian) is continued in K: K = 1 from the describing function, then K -> 2K with the
new harmonics zero.

Friction laws (``law``):
- ``smooth``: the arctan smoothing (30) with slope eps, the kernel's own definition.
- ``projected``: a Filippov-consistent regularisation of the set-valued law,
  g = clip(-w1 - kappa (w2 + v0), 0, lambda): off Sigma it is 0 or lambda, on Sigma it is the
  sliding value -w1 that keeps w2 = -v0 (the projection of the equivalent control onto
  [0, lambda]); kappa is the rate at which w2 is pulled back onto Sigma.
All quantities are dimensionless (MODEL.md section 3).
"""

from __future__ import annotations

import math
import time

import numpy as np
from scipy.optimize import root

from fmu_drill.errors import ParameterError, check_int, check_positive
from fmu_drill.jit import njit
from fmu_drill.numerics import axial_model as AK
from fmu_drill.physics.axial import AxialParams, MethodOptions, friction_slope, param_vector

LAWS = ("smooth", "projected")
K_MAX = 512


@njit
def _smooth_samples(w2, P):
    out = np.empty_like(w2)
    for i in range(w2.size):
        out[i] = AK.friction(AK.SMOOTH, w2[i], P)
    return out


def friction_samples(law: str, w1: np.ndarray, w2: np.ndarray, p: AxialParams,
                     eps: float, kappa: float):
    """g and its partial derivatives (dg/dw1, dg/dw2) at the samples, for ``law``."""
    if law == "smooth":
        o = MethodOptions("smooth", eps=eps)
        g = _smooth_samples(np.ascontiguousarray(w2, dtype=float), param_vector(p, o))
        return g, np.zeros_like(w2), friction_slope(np.full(w2.shape, AK.SMOOTH), w2, p, o)
    u = -w1 - kappa * (w2 + p.v0)
    inside = (u > 0.0) & (u < p.lambda_)
    g = np.clip(u, 0.0, p.lambda_)
    return g, -inside.astype(float), -kappa * inside


def _E(k, om, tau):
    z = 1j * k * om
    e = np.exp(-z * tau)
    E = (e - 1.0) / z
    dE = (-tau * e * z - (e - 1.0)) / (z * z) * (1j * k)  # d E / d omega
    return E, dE


def _unpack(x, K):
    W = np.zeros(K, dtype=complex)
    W[0] = x[1]
    if K > 1:
        W[1:] = x[3::2] + 1j * x[4::2]
    return x[0], W, x[2]


def _pack(b, W, om):
    rest = np.column_stack([W[1:].real, W[1:].imag]).ravel()
    return np.concatenate([[b, W[0].real, om], rest])


def series(theta: np.ndarray, b: float, W: np.ndarray) -> np.ndarray:
    """b + 2 Re sum_k W_k e^{i k theta} at the angles theta."""
    k = np.arange(1, W.size + 1)
    return b + 2.0 * np.real(np.exp(1j * np.outer(theta, k)) @ W)


def _synth(c0, C, N):
    spec = np.zeros(N // 2 + 1, dtype=complex)
    spec[0] = N * c0
    spec[1:C.size + 1] = N * C
    return np.fft.irfft(spec, N)


class AFTSystem:
    """The residual (28_0), (28_k) and its Jacobian for fixed K and N (real unknowns x =
    [b, Re W_1, omega, Re W_2, Im W_2, ..., Re W_K, Im W_K]; residual [R_0, Re/Im R_1..K])."""

    def __init__(self, p: AxialParams, K: int, N: int, law: str, eps: float, kappa: float):
        self.p, self.K, self.N, self.law, self.eps, self.kappa = p, K, N, law, eps, kappa
        self.theta = 2 * math.pi * np.arange(N) / N
        k = np.arange(1, K + 1)
        self.k = k
        self.cos = 2.0 * np.cos(np.outer(self.theta, k))  # d w2 / d Re W_k
        self.sin = -2.0 * np.sin(np.outer(self.theta, k))  # d w2 / d Im W_k

    def fields(self, x):
        b, W, om = _unpack(x, self.K)
        E, dE = _E(self.k, om, self.p.tau)
        w2 = _synth(b, W, self.N)
        w1 = _synth(-self.p.tau * b, E * W, self.N)
        return b, W, om, E, dE, w1, w2

    def residual(self, x, jac: bool = True):
        K, N, p = self.K, self.N, self.p
        b, W, om, E, dE, w1, w2 = self.fields(x)
        g, g1, g2 = friction_samples(self.law, w1, w2, p, self.eps, self.kappa)
        G = np.fft.rfft(g)[:K + 1] / N
        L = 1j * self.k * om - E
        Rc = L * W - G[1:]
        F = np.concatenate([[G[0].real - p.tau * b], np.column_stack([Rc.real, Rc.imag]).ravel()])
        if not jac:
            return F
        # time-domain derivatives of w2 and w1 with respect to each unknown
        nx = 2 * K + 1
        D2 = np.zeros((N, nx))
        D1 = np.zeros((N, nx))
        D2[:, 0] = 1.0
        D1[:, 0] = -p.tau
        ER, EI = E.real, E.imag
        # w1 = -tau b + sum_k (cos_k Re(E_k W_k) + sin_k Im(E_k W_k)) with cos_k = 2 cos k theta
        D2[:, 1] = self.cos[:, 0]
        D1[:, 1] = self.cos[:, 0] * ER[0] + self.sin[:, 0] * EI[0]
        dEW = dE * W
        D1[:, 2] = self.cos @ dEW.real + self.sin @ dEW.imag
        if K > 1:
            D2[:, 3::2] = self.cos[:, 1:]
            D2[:, 4::2] = self.sin[:, 1:]
            D1[:, 3::2] = self.cos[:, 1:] * ER[1:] + self.sin[:, 1:] * EI[1:]
            D1[:, 4::2] = -self.cos[:, 1:] * EI[1:] + self.sin[:, 1:] * ER[1:]
        dg = g2[:, None] * D2 + g1[:, None] * D1
        dG = np.fft.rfft(dg, axis=0)[:K + 1] / N
        J = np.zeros((K + 1, nx), dtype=complex)  # rows R_0, R_1..R_K (complex), cols x
        J[0] = dG[0]
        J[0, 0] -= p.tau
        J[1:] = -dG[1:]
        J[1, 1] += L[0]
        J[1:, 2] += (1j * self.k - dE) * W
        if K > 1:
            idx = np.arange(1, K)
            J[1 + idx, 3 + 2 * (idx - 1)] += L[1:]
            J[1 + idx, 4 + 2 * (idx - 1)] += 1j * L[1:]
        Jr = np.empty((nx, nx))
        Jr[0] = J[0].real
        Jr[1::2] = J[1:].real
        Jr[2::2] = J[1:].imag
        return F, Jr


def solve_k(p: AxialParams, K: int, start: tuple, law: str = "smooth", eps: float = 100.0,
            kappa: float = 1e3, n_samples: int | None = None, tol: float = 1e-10) -> dict:
    """Harmonic balance with K harmonics from ``start`` = (b, W, omega) (W padded with zeros
    or truncated to K). Returns b, W, omega, residual, nfev, converged, reason."""
    N = n_samples or max(8 * K, 256)
    if N < 4 * K:
        raise ParameterError("n_samples", N, f">= 4 K = {4 * K}")
    b0, W0, om0 = start
    W0 = np.concatenate([np.asarray(W0, dtype=complex), np.zeros(max(0, K - len(W0)))])[:K]
    W0 = W0 * np.exp(-1j * np.angle(W0[0]) * np.arange(1, K + 1))  # phase: Im W_1 = 0
    sysm = AFTSystem(p, K, N, law, eps, kappa)
    x0 = _pack(b0, W0, om0)
    with np.errstate(all="ignore"):
        sol = root(sysm.residual, x0, jac=True, method="hybr", options={"xtol": 1e-13})
    x = sol.x
    res = float(np.abs(sysm.residual(x, jac=False)).max()) if np.all(np.isfinite(x)) else math.inf
    b, W, om = _unpack(x, K)
    scale = max(abs(b), 2 * abs(W[0]), p.v0)
    reason = ""
    if not np.isfinite(res) or res > tol * scale:
        reason = f"K={K}: Newton did not converge ({sol.message.strip()}; residual {res:.3g})"
    elif om <= 0 or W[0].real <= 1e-9 * scale:
        reason = f"K={K}: converged to a degenerate solution (omega {om:.3g}, W_1 {W[0]:.3g})"
    tail = float(np.abs(W[K // 2:]).max() / np.abs(W).max()) if K > 1 else math.nan
    return {"K": K, "N": N, "b": b, "W": W, "omega": om, "residual": res, "nfev": int(sol.nfev),
            "converged": not reason, "reason": reason, "tail": tail}


def continuation_in_k(p: AxialParams, Ks, start: tuple, law: str = "smooth",
                      eps: float = 100.0, kappa: float = 1e3, n_samples: int | None = None,
                      tol: float = 1e-10, progress=None, spectrum: tuple | None = None
                      ) -> list[dict]:
    """Solve for every K of ``Ks`` (increasing), each started from the previous solution.

    With ``spectrum`` = (b, W, omega) of a simulated or shot cycle, each K starts from it
    truncated to K (continuation from K_prev is the fallback: at large delays the
    continuation can follow a spurious branch of the truncated balance, measured at tau = 8).
    A K that fails is retried from the intermediate size (K_prev + K)/2; after a failure
    the later K are not attempted (their entries say so). Each entry's ``start`` says where
    it started from."""
    Ks = sorted({check_int("harmonics", int(K), 1, K_MAX) for K in Ks})
    check_positive("eps", eps)
    check_positive("kappa", kappa)
    if law not in LAWS:
        raise ParameterError("law", law, "one of " + ", ".join(LAWS))
    out, cur, broken = [], start, ""
    for K in Ks:
        if broken:
            out.append({"K": K, "converged": False, "reason": f"not attempted ({broken})"})
            continue
        t0 = time.perf_counter()
        s = {"converged": False}
        if spectrum is not None and K > 1:  # the known cycle's spectrum: it picks its branch
            s = solve_k(p, K, (spectrum[0], spectrum[1][:K], spectrum[2]), law, eps, kappa,
                        n_samples, tol)
            s["start"] = "reference spectrum"
        if not s["converged"]:
            first = s.get("reason", "")
            s = solve_k(p, K, cur, law, eps, kappa, n_samples, tol)
            s["start"] = "continuation in K"
            if first and not s["converged"]:
                s["reason"] = f"from the reference spectrum: {first}; then: {s['reason']}"
        if not s["converged"] and len(cur[1]) < K:  # refine the continuation step
            mid = (len(cur[1]) + K) // 2
            if mid > len(cur[1]):
                m = solve_k(p, mid, cur, law, eps, kappa, n_samples, tol)
                if m["converged"]:
                    s = solve_k(p, K, (m["b"], m["W"], m["omega"]), law, eps, kappa,
                                n_samples, tol)
                    s["start"] = f"continuation in K via K={mid}"
        s["time_s"] = time.perf_counter() - t0
        out.append(s)
        if s["converged"]:
            cur = (s["b"], s["W"], s["omega"])
        elif spectrum is None:  # later K have no start left
            broken = f"K={K} failed"
        if progress is not None:
            progress(K)
    return out


def homotopy(p: AxialParams, K: int, start: dict, law: str, eps: float, kappa: float,
             from_value: float, n_samples: int | None = None, tol: float = 1e-10,
             max_solves: int = 40) -> dict:
    """Continue a K-harmonic solution of ``law`` in its stiffness (eps for smooth, kappa for
    projected) from ``from_value`` up to the target, with adaptive geometric steps."""
    target = eps if law == "smooth" else kappa
    val, cur, f, n = from_value, start, 2.0, 0
    while val < target and n < max_solves:
        nv = min(target, val * f)
        s = solve_k(p, K, (cur["b"], cur["W"], cur["omega"]), law,
                    nv if law == "smooth" else eps, nv if law == "projected" else kappa,
                    n_samples, tol)
        n += 1
        if s["converged"]:
            cur, val, f = s, nv, min(2.0 * f, 10.0)
        else:
            f = math.sqrt(f)
            if f < 1.02:
                s["reason"] += f" (homotopy stalled at {val:.4g} of {target:.4g})"
                s["homotopy_solves"] = n
                return s
    if val < target:
        return {**cur, "converged": False, "homotopy_solves": n,
                "reason": f"K={K}: homotopy did not reach {target:.4g} in {n} solves"}
    return {**cur, "homotopy_solves": n}


EASY = 10.0  # eps or kappa at which continuation in K from the DFM converges (measured)


def harmonic_balance(p: AxialParams, Ks, start: tuple, law: str = "smooth",
                     eps: float = 100.0, kappa: float = 1e3, n_samples: int | None = None,
                     tol: float = 1e-10, progress=None, spectrum: tuple | None = None
                     ) -> list[dict]:
    """Harmonic balance for every K of ``Ks``: continuation in K at the target stiffness
    (with ``spectrum``, the truncated spectrum of a known cycle, as a second start); a K that
    fails there is redone from the continuation in K at the easy stiffness EASY = 10
    followed by a homotopy in eps (or kappa) up to the target. Failures are entries with
    converged False and the reason."""
    target = eps if law == "smooth" else kappa
    easy = min(EASY, target)
    direct = continuation_in_k(p, Ks, start, law, eps, kappa, n_samples, tol,
                               spectrum=spectrum)
    if all(s["converged"] for s in direct):
        if progress is not None:
            progress(len(direct))
        return direct
    base = continuation_in_k(p, Ks, start, law, easy if law == "smooth" else eps,
                             easy if law == "projected" else kappa, n_samples, tol)
    out = []
    for d, b in zip(direct, base, strict=True):
        if d["converged"]:
            out.append(d)
        elif not b["converged"]:
            out.append({**b, "reason": f"{b['reason']} (at the easy stiffness {easy:g})"})
        else:
            t0 = time.perf_counter()
            s = homotopy(p, b["K"], b, law, eps, kappa, easy, n_samples, tol)
            s["start"] = f"{b['start']} at {easy:g}, homotopy to {target:g}"
            s["time_s"] = b.get("time_s", 0.0) + time.perf_counter() - t0
            out.append(s)
        if progress is not None:
            progress(1)
    return out


def w1_series_coefficients(p: AxialParams, b: float, W: np.ndarray, omega: float):
    """(W1_0, W1_k) of w1 from (27_k) and the constraint (34)."""
    E, _ = _E(np.arange(1, W.size + 1), omega, p.tau)
    return -p.tau * b, E * W


def sample_orbit(p: AxialParams, sol: dict, M: int = 1024):
    """t, w1, w2 of a harmonic-balance solution on M points of one period (t from 0 to T)."""
    W1_0, W1 = w1_series_coefficients(p, sol["b"], sol["W"], sol["omega"])
    w2 = _synth(sol["b"], sol["W"], M)
    w1 = _synth(W1_0, W1, M)
    t = 2 * math.pi * np.arange(M + 1) / (M * sol["omega"])
    return t, np.append(w1, w1[0]), np.append(w2, w2[0])


def _resample(t, y, T, M, smooth: bool):
    from scipy.interpolate import CubicSpline, PchipInterpolator

    s = np.arange(M) * T / M
    y = np.asarray(y, dtype=float).copy()
    keep = np.concatenate([[True], np.diff(t) > 1e-12 * T])
    t, y = t[keep], y[keep]
    if smooth:
        y[-1] = y[0]
        return CubicSpline(t, y, bc_type="periodic")(s)
    # Filippov orbit: kinks at the events; shape-preserving, no ringing
    tt = np.concatenate([t[:-1] - T, t, t[1:] + T])
    yy = np.concatenate([y[:-1], y, y[1:]])
    return PchipInterpolator(tt, yy)(s)


def reference_spectrum(ref, M: int = 4096) -> dict:
    """Fourier coefficients of a reference cycle (an AnalysisResult over one period) with
    its phase shifted so that Im of the first harmonic of w2 is 0 (the HB phase)."""
    smooth = ref.options.get("method", "filippov") == "smooth"
    T = ref.period
    w1 = _resample(ref.orbit_t, ref.orbit_w1, T, M, smooth)
    w2 = _resample(ref.orbit_t, ref.orbit_w2, T, M, smooth)
    C1, C2 = np.fft.rfft(w1) / M, np.fft.rfft(w2) / M
    k = np.arange(C2.size)
    rot = np.exp(-1j * np.angle(C2[1]) * k)
    return {"T": T, "M": M, "C1": C1 * rot, "C2": C2 * rot, "smooth": smooth}


def orbit_errors(p: AxialParams, sol: dict, spec: dict) -> dict:
    """Errors of a harmonic-balance solution against a reference spectrum: period (relative),
    means of w1 and w2, half range of w2, and max / RMS errors of the phase-aligned orbit."""
    M = spec["M"]
    W1_0, W1 = w1_series_coefficients(p, sol["b"], sol["W"], sol["omega"])
    K = sol["W"].size
    w2 = _synth(sol["b"], sol["W"][:M // 2 - 1], M)
    w1 = _synth(W1_0, W1[:M // 2 - 1], M)
    r1 = np.fft.irfft(spec["C1"] * M, M)
    r2 = np.fft.irfft(spec["C2"] * M, M)
    T = 2 * math.pi / sol["omega"]
    amp = 0.5 * (r2.max() - r2.min())
    return {"K": K, "period": T, "period_error": abs(T - spec["T"]) / spec["T"],
            "mean_w2_error": abs(sol["b"] - spec["C2"][0].real),
            "mean_w1_error": abs(W1_0 - spec["C1"][0].real),
            "amplitude_w2_error": abs(0.5 * (w2.max() - w2.min()) - amp) / amp,
            "orbit_max_error_w2": float(np.abs(w2 - r2).max()),
            "orbit_rms_error_w2": float(np.sqrt(np.mean((w2 - r2) ** 2))),
            "orbit_max_error_w1": float(np.abs(w1 - r1).max()),
            "orbit_rms_error_w1": float(np.sqrt(np.mean((w1 - r1) ** 2)))}
