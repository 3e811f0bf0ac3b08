"""Roots of a characteristic function: the rightmost up to a frequency, polished by Newton,
and the number with Re s > 0 certified by the argument principle (issue 17 item 2).

``f`` is an entire function of s, real on the real axis (f(conj s) = conj f(s)), evaluated
on arrays (:meth:`fmu_drill.numerics.stability.LinearDrilling.characteristic`).

* Count (:func:`unstable_count`): the winding number of f on the boundary of the rectangle
  [0, sigma_max] x [-w_max, w_max]; by the symmetry only the upper half is sampled (from
  sigma_max up, left along Im s = w_max, down the imaginary axis to 0) and the count is its
  change of argument over pi. The samples are refined (midpoints) until every step of the
  argument is below pi/4; a step that stays above it on a segment shorter than 1e-9 of the
  contour, or more than ``max_points`` samples, fails the certificate with the reason. With
  the bound that no root lies right of sigma_max, the count is the number of roots with
  Re s > 0 and |Im s| <= w_max (a complex pair counts two).
* Search (:func:`search_roots`): local minima of |f| on a grid over [re_min, sigma_max] x
  [0, w_max], Newton (central-difference derivative) from each until the step is below
  ``tol`` (1e-10 1/s), duplicates merged.
* :func:`certified_roots` combines them: the roots found with Re > 0 must number the count
  (else the grid is refined once, then ``certified`` is False with the reason); a root
  within 1e-8 of the imaginary axis or of Im s = w_max also fails the certificate.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

PHASE_STEP = math.pi / 4


@dataclass
class RootSet:
    """Roots (Im >= 0, rightmost first) in [re_min, sigma_max] x [0, w_max] and the count.

    roots: complex [1/s]; steps: the last Newton step of each [1/s]; residual: |f| there
    (normalised f); unstable_count: roots with Re > 0, |Im| <= w_max (pairs count two) by
    the argument principle (None if it failed); certified: the count holds (reason if
    not); points: samples on the contour."""

    roots: np.ndarray
    steps: np.ndarray
    residual: np.ndarray
    unstable_count: int | None
    certified: bool
    reason: str | None
    sigma_max: float
    omega_max: float
    re_min: float
    points: int = 0
    found_unstable: int = 0
    info: dict = field(default_factory=dict)

    @property
    def rightmost(self) -> complex | None:
        return complex(self.roots[0]) if self.roots.size else None

    def to_dict(self, max_roots: int = 20) -> dict:
        """The JSON of issue 17: ``roots`` (objects with ``re`` [1/s], ``freq_hz`` [Hz],
        ``newton_step`` [1/s], rightmost first, at most ``max_roots``), ``rightmost``,
        ``unstable_count``, ``certified`` (and ``reason``), ``fmax_hz``, ``sigma_max``."""
        def root(z, st):
            return {"re": float(z.real), "freq_hz": float(z.imag / (2 * math.pi)),
                    "im": float(z.imag), "newton_step": float(st)}

        rows = [root(z, st) for z, st in zip(self.roots[:max_roots], self.steps[:max_roots],
                                             strict=True)]
        return {"roots": rows, "rightmost": rows[0] if rows else None,
                "unstable_count": self.unstable_count, "certified": self.certified,
                "reason": self.reason, "fmax_hz": self.omega_max / (2 * math.pi),
                "sigma_max": self.sigma_max, "re_min": self.re_min,
                "roots_found": int(self.roots.size), "contour_points": self.points,
                "units": {"re": "1/s", "freq_hz": "Hz", "im": "rad/s", "sigma_max": "1/s"}}


def _polyline(corners) -> callable:
    """t in [0, len(corners) - 1] -> the point on the polyline through ``corners``."""
    c = np.asarray(corners, dtype=complex)

    def path(t):
        t = np.asarray(t, dtype=float)
        k = np.minimum(np.floor(t).astype(int), c.size - 2)
        return c[k] + (t - k) * (c[k + 1] - c[k])

    return path


def _argument(f, path, tmax: float, n0: int, max_points: int
              ) -> tuple[float | None, str | None, int]:
    """(change of the argument of f along path(t), t in [0, tmax], reason, samples): the
    samples refined at the midpoints until every step is below pi/4 (module docstring)."""
    t = np.linspace(0.0, tmax, n0)
    v = f(path(t))
    for _ in range(60):
        if not np.all(np.isfinite(v)):
            return None, "the characteristic function is not finite on the contour", t.size
        if np.any(v == 0):
            return None, "the contour passes through a root", t.size
        d = np.angle(v[1:] / v[:-1])
        bad = np.abs(d) > PHASE_STEP
        if not np.any(bad):
            return float(np.sum(d)), None, t.size
        short = bad & (np.diff(t) < 1e-9 * tmax)
        if np.any(short):
            s0 = complex(path(t[int(np.argmax(short))]))
            return None, (f"the contour passes within 1e-9 of a root (near s = {s0.real:.4g} "
                          f"{s0.imag:+.4g}i 1/s)"), t.size
        if t.size + int(bad.sum()) > max_points:
            return None, f"the sampling did not resolve the argument in {max_points} points", \
                t.size
        mid = 0.5 * (t[:-1][bad] + t[1:][bad])
        vm = f(path(mid))
        order = np.argsort(np.concatenate([t, mid]), kind="stable")
        t = np.concatenate([t, mid])[order]
        v = np.concatenate([v, vm])[order]
    return None, "the sampling did not converge in 60 refinements", t.size


def _whole(total: float | None, reason, per: float):
    if total is None:
        return None, reason
    k = total / per
    if abs(k - round(k)) > 0.05:
        return None, f"the change of argument ({k:.3f} turns) is not whole"
    return int(round(k)), None


def unstable_count(f, sigma: float, wmax: float, n0: int = 2000,
                   max_points: int = 400_000) -> tuple[int | None, str | None, int]:
    """(count, reason, samples): the argument principle on [0, sigma] x [-wmax, wmax]
    (module docstring); count None with the reason when it cannot be certified."""
    path = _polyline([sigma, sigma + 1j * wmax, 1j * wmax, 0.0])  # the upper half
    total, reason, n = _argument(f, path, 3.0, n0, max_points)
    k, reason = _whole(total, reason, math.pi)
    return k, reason, n


def rectangle_count(f, x0: float, x1: float, y0: float, y1: float, n0: int = 400,
                    max_points: int = 200_000) -> tuple[int | None, str | None]:
    """The number of roots inside [x0, x1] x [y0, y1] (argument principle), or None and why."""
    path = _polyline([x0 + 1j * y0, x1 + 1j * y0, x1 + 1j * y1, x0 + 1j * y1, x0 + 1j * y0])
    total, reason, _ = _argument(f, path, 4.0, n0, max_points)
    return _whole(total, reason, 2 * math.pi)


def newton(f, z: np.ndarray, tol: float = 1e-10, maxit: int = 40, box=None
           ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Newton from every start in ``z`` at once (derivative by central differences of
    step 1e-6 (1 + |z|)): (roots, last step, converged). ``box`` (re_lo, re_hi, im_lo,
    im_hi): a start that leaves it is given up."""
    z = np.array(z, dtype=complex)
    step = np.full(z.shape, np.inf)
    done = np.zeros(z.shape, dtype=bool)
    for _ in range(maxit):
        act = ~done
        if not np.any(act):
            break
        za = z[act]
        h = 1e-6 * (1.0 + np.abs(za))
        fz = f(za)
        df = (f(za + h) - f(za - h)) / (2 * h)
        with np.errstate(all="ignore"):
            dz = np.where(df != 0, fz / df, np.inf)
            dz = np.where(np.isfinite(dz), dz, np.inf)
            lim = 0.5 * (1.0 + np.abs(za))  # damp wild steps
            dz = np.where(np.abs(dz) > lim, dz / np.abs(dz) * lim, dz)
        znew = za - dz
        z[act] = np.where(np.isfinite(znew), znew, za)
        st = np.abs(dz)
        step[act] = st
        out = ~np.isfinite(znew)
        if box is not None:
            zz = z[act]
            out |= ((zz.real < box[0]) | (zz.real > box[1]) | (zz.imag < box[2])
                    | (zz.imag > box[3]))
        done[act] = (st < tol) | out
    conv = step < tol
    return z, step, conv


def _grid(re_min: float, sigma: float, wmax: float, dw: float, fine: float,
          im_min: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """Real parts: step ``fine`` up to Re 2, 5 fine steps up to 10, then 12 columns to
    sigma (roots separate mostly in frequency; a root missed shows in the count)."""
    a = min(sigma, 2.0)
    re = [np.linspace(re_min, a, max(8, int(math.ceil((a - re_min) / fine)) + 1))]
    if sigma > a:
        b = min(sigma, 10.0)
        re.append(np.linspace(a, b, max(2, int(math.ceil((b - a) / (5 * fine))) + 1))[1:])
    if sigma > 10.0:
        re.append(np.linspace(10.0, sigma, 13)[1:])
    im = np.linspace(im_min, wmax, max(8, int(math.ceil((wmax - im_min) / dw)) + 1))
    return np.concatenate(re), im


def search_roots(f, re_min: float, sigma: float, wmax: float, dw: float,
                 fine: float = 0.1, tol: float = 1e-10, im_min: float = 0.0):
    """(roots, steps): Newton from the local minima of |f| on the grid (module docstring);
    roots in [re_min, sigma] x [0, wmax], merged, rightmost first."""
    re, im = _grid(re_min, sigma, wmax, dw, fine, im_min)
    S = re[None, :] + 1j * im[:, None]
    a = np.abs(f(S))
    a = np.where(np.isfinite(a), a, np.inf)
    p = np.pad(a, 1, constant_values=np.inf)
    c = p[1:-1, 1:-1]
    m = ((c <= p[:-2, 1:-1]) & (c <= p[2:, 1:-1]) & (c <= p[1:-1, :-2]) & (c <= p[1:-1, 2:])
         & np.isfinite(c))
    starts = S[m]
    pad = 0.25 * (wmax - im_min) + 1.0
    z, step, conv = newton(f, starts, tol=tol, box=(re_min - pad, sigma + pad, im_min - pad,
                                                     wmax + pad))
    keep = conv & (z.real >= re_min - 1e-9) & (z.real <= sigma) & (z.imag >= -1e-7) & (
        z.imag <= wmax * (1 + 1e-9))
    z, step = z[keep], step[keep]
    z = np.where(np.abs(z.imag) < 1e-7, z.real + 0j, z)
    order = np.argsort(-z.real, kind="stable")
    out, st = [], []
    for zi, si in zip(z[order], step[order], strict=True):
        if all(abs(zi - w) > 1e-6 * (1 + abs(w)) for w in out):
            out.append(complex(zi))
            st.append(float(si))
    return np.array(out, dtype=complex), np.array(st)


def _count_found(roots: np.ndarray, wmax: float) -> int:
    r = roots[(roots.real > 0) & (roots.imag <= wmax)]
    return int(sum(1 if z.imag == 0 else 2 for z in r))


def _merge(roots, steps, more, msteps):
    out, st = list(roots), list(steps)
    for z, s in zip(more, msteps, strict=True):
        if all(abs(z - w) > 1e-6 * (1 + abs(w)) for w in out):
            out.append(complex(z))
            st.append(float(s))
    order = np.argsort(-np.array(out).real, kind="stable")
    return np.array(out, dtype=complex)[order], np.array(st)[order]


def _fill_bands(f, roots, steps, sigma: float, wmax: float, dw: float, tol: float):
    """Count the roots with Re > 0 in frequency bands of 16 grid rows (argument principle on
    each band's rectangle) and search again, 8 times finer, where fewer were found."""
    width = 16 * dw
    edges = np.arange(0.0, wmax + width, width)
    edges[-1] = wmax
    edges[0] = -0.5 * dw  # the first band holds the real axis
    for lo, hi in zip(edges[:-1], edges[1:], strict=True):
        n, _ = rectangle_count(f, 0.0, sigma, lo, hi)
        r = roots[roots.real > 0]
        have = int(np.sum((r.imag >= lo) & (r.imag < hi))) + int(
            np.sum((r.imag > 0) & (-r.imag >= lo)))  # a conjugate inside the first band
        if n is None or n <= have:
            continue
        more, mst = search_roots(f, 0.0, sigma, hi, dw / 8, fine=0.02, tol=tol, im_min=max(
            0.0, lo))
        roots, steps = _merge(roots, steps, more, mst)
    return roots, steps


def certified_roots(f, sigma: float, wmax: float, re_min: float, dw: float,
                    sigma_reason: str | None = None, tol: float = 1e-10) -> RootSet:
    """The roots and the certified count (module docstring)."""
    count, reason, pts = unstable_count(f, sigma, wmax)
    roots, steps = search_roots(f, re_min, sigma, wmax, dw, tol=tol)
    found = _count_found(roots, wmax)
    if count is not None and found != count:  # find the missing ones band by band
        roots, steps = _fill_bands(f, roots, steps, sigma, wmax, dw, tol)
        found = _count_found(roots, wmax)
    if reason is None and sigma_reason is not None:
        reason = sigma_reason
    if reason is None and found != count:
        reason = (f"the search found {found} roots with Re > 0 below the frequency limit, "
                  f"the argument principle counts {count}")
    near = roots[(np.abs(roots.real) < 1e-8) | (np.abs(roots.imag - wmax) < 1e-8)]
    if reason is None and near.size:
        reason = f"a root lies within 1e-8 of the contour (s = {complex(near[0]):.6g})"
    res = np.abs(f(roots)) if roots.size else np.zeros(0)
    return RootSet(roots=roots, steps=steps, residual=res, unstable_count=count,
                   certified=reason is None, reason=reason, sigma_max=sigma, omega_max=wmax,
                   re_min=re_min, points=pts, found_unstable=found)


__all__ = ["RootSet", "unstable_count", "newton", "search_roots", "certified_roots"]
