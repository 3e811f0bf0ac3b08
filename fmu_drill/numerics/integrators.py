"""Resumable integrator of the axial equation: the Python side of :mod:`.axial_model`.

``AxialIntegrator`` owns every buffer the kernel works on (history, breaking points, output,
events) and nothing else, so its whole state can be copied, restored and serialized exactly:
the FMU of the co-simulation calls :meth:`advance` once per communication step and rolls
back with :meth:`get_state`/:meth:`set_state`.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ..errors import NumericalError, ParameterError, check_finite
from ..physics.axial import METHODS, AxialParams, MethodOptions, param_vector
from . import axial_model as K
from . import budget
from .buffers import BufferedKernelDriver, IntegratorState  # noqa: F401 (re-exported)
from .hermite import hist_integral


@dataclass(frozen=True)
class HistoryNodes:
    """An initial history of w2 given as cubic Hermite nodes on [-tau, 0].

    theta: non-decreasing times from -tau to 0; w2: values; slope_left, slope_right: one-sided
    slopes dw2/dtheta. A kink is a node whose slopes differ; a jump is a time written twice
    (the left value and slope first, then the right ones), as a perturbation of a history
    with a kink has (the shooting method's split basis). Every interior kink or jump schedules
    the breaking point theta + tau, where the delayed term has it.
    """

    theta: np.ndarray
    w2: np.ndarray
    slope_left: np.ndarray
    slope_right: np.ndarray

    @classmethod
    def from_duplicated(cls, theta, w2, slope) -> HistoryNodes:
        """Nodes in which every break is written twice, each copy with its one-sided slope."""
        slope = np.asarray(slope, dtype=float)
        return cls(np.asarray(theta, dtype=float), np.asarray(w2, dtype=float), slope, slope)

    def breaks(self) -> np.ndarray:
        """Interior times of the kinks and jumps."""
        th = self.theta
        dup = np.concatenate([np.diff(th) == 0, [False]])
        kink = self.slope_left != self.slope_right
        inner = (th > th[0]) & (th < th[-1])
        return np.unique(th[(dup | kink) & inner])


History = Callable[[np.ndarray], np.ndarray] | np.ndarray | HistoryNodes | None

_OUT_CHUNK = 1 << 15
_EV_CHUNK = 1 << 10


class IntegrationError(NumericalError):
    """The integration cannot continue (no history for a delayed value, Zeno behaviour)."""


def default_history(p: AxialParams) -> Callable[[np.ndarray], np.ndarray]:
    """Small sine at the Hopf frequency sqrt(2), amplitude 0.1 v0 (well off Sigma)."""
    amp = 0.1 * p.v0

    def phi(theta):
        return amp * np.sin(math.sqrt(2.0) * np.asarray(theta, dtype=float))

    return phi


def tabulate_history(history: History, p: AxialParams, h: float) -> HistoryNodes:
    """Hermite nodes on [-tau, 0] of a callable, an array or a :class:`HistoryNodes` history.

    An array holds samples of w2 on a uniform grid over [-tau, 0] (at least 2 values); its
    slopes come from a cubic spline (4 or more samples) or are piecewise linear.
    """
    tau = p.tau
    if history is None:
        history = default_history(p)
    if isinstance(history, HistoryNodes):
        th = np.asarray(history.theta, dtype=float)
        arrays = [np.asarray(a, dtype=float) for a in
                  (history.w2, history.slope_left, history.slope_right)]
        if th.ndim != 1 or th.size < 2 or any(a.shape != th.shape for a in arrays):
            raise ParameterError("history", "HistoryNodes of mismatched shapes",
                                 "1-D arrays of equal length >= 2")
        if not (np.all(np.diff(th) >= 0) and np.all(th[2:] > th[:-2])
                and abs(th[0] + tau) <= 1e-9 * tau and abs(th[-1]) <= 1e-9 * tau
                and th[1] > th[0] and th[-1] > th[-2]):
            raise ParameterError("history", "HistoryNodes.theta",
                                 f"non-decreasing from -tau = {-tau:g} to 0 (no time more "
                                 "than twice, none at the ends)")
        if not all(np.all(np.isfinite(a)) for a in arrays):
            raise ParameterError("history", "non-finite values", "finite nodes")
        th = th.copy()
        th[0], th[-1] = -tau, 0.0
        return HistoryNodes(th, *arrays)
    if callable(history):
        m = max(4, math.ceil(tau / h - 1e-9))
        th = np.linspace(-tau, 0.0, m + 1)
        try:
            y = np.asarray(history(th), dtype=float)
        except Exception as exc:  # noqa: BLE001 - user code: report, do not crash
            raise ParameterError("history", history, f"a callable w2(theta) ({exc})") from None
        if y.shape != th.shape:
            y = np.array([float(history(x)) for x in th])
        d = 1e-6 * max(1.0, tau)
        yp = np.asarray(history(th + d), dtype=float).reshape(th.shape)
        ym = np.asarray(history(th - d), dtype=float).reshape(th.shape)
        dy = (yp - ym) / (2 * d)
    else:
        y = np.asarray(history, dtype=float)
        if y.ndim != 1 or y.size < 2:
            raise ParameterError("history", f"array of shape {y.shape}",
                                 "a 1-D array of >= 2 samples of w2 on [-tau, 0]")
        th = np.linspace(-tau, 0.0, y.size)
        if y.size >= 4:
            from scipy.interpolate import CubicSpline

            dy = CubicSpline(th, y)(th, 1)
        else:
            dy = np.gradient(y, th)
    if not (np.all(np.isfinite(y)) and np.all(np.isfinite(dy))):
        raise ParameterError("history", "non-finite values", "finite values of w2 on [-tau, 0]")
    return HistoryNodes(th, y, dy, dy.copy())


class AxialIntegrator(BufferedKernelDriver):
    """Integrator of (27)-(28) with a dense, bounded delay history.

    Parameters: ``params`` (taubar, lambda, vbar0), ``options`` (method and settings),
    ``history`` (w2 on [-tau, 0]: callable, uniform samples, or None for the default sine),
    ``w1_0`` (w1(0); None applies the constraint (34) w1(0) = -int w2, i.e. I = 0),
    ``invariant`` (alternatively, the value of I: w1(0) = I - int w2; the member of the
    continuum of cycles),
    ``record_stride`` (record every k-th node into the trajectory, 0 = none; events and mode
    changes are always recorded when recording), ``bound`` (|w| beyond which the solution is
    declared unbounded), ``keep`` (trailing window of the record kept, in time units; None:
    everything) and ``keep_nodes`` (at most this many nodes kept; None: no cap), see
    :meth:`~.buffers.BufferedKernelDriver.set_keep`.

    The delay history is estimated before it is allocated: beyond the memory budget
    (:mod:`.budget`) a ParameterError names tau (or h, when h is below its default) and the
    limit.
    """

    _STATE = ("HT", "HY", "HFM", "HFP", "OUT", "EV", "S", "FS", "P")
    _K = K
    _ERROR = IntegrationError

    def __init__(self, params: AxialParams, options: MethodOptions | None = None,
                 history: History = None, w1_0: float | None = None, record_stride: int = 1,
                 bound: float | None = None, invariant: float | None = None,
                 keep: float | None = None, keep_nodes: int | None = None):
        self.params = params
        self.options = options or MethodOptions()
        o = self.options
        if record_stride < 0:
            raise ParameterError("record_stride", record_stride, "an integer >= 0")
        self.set_keep(keep, keep_nodes)
        if bound is None:
            bound = 1e4 * max(1.0, params.lambda_, params.v0)
        self.P = param_vector(params, o, bound)
        h = self.P[K.P_H]
        check_history(params, o)
        nodes = tabulate_history(history, params, h)
        th, y = nodes.theta, nodes.w2
        m = th.size
        cap = 4 * (math.ceil(params.tau / h) + m + 64)
        self.HT = np.zeros(cap)
        self.HY = np.zeros((cap, 2))
        self.HFM = np.zeros((cap, 2))
        self.HFP = np.zeros((cap, 2))
        self.HT[:m] = th
        self.HY[:m, 1] = y
        self.HFM[:m, 1] = nodes.slope_left
        self.HFP[:m, 1] = nodes.slope_right
        S = np.zeros(K.N_SINT, dtype=np.int64)
        S[K.S_N] = m
        S[K.S_METHOD] = METHODS[o.method]
        S[K.S_STRIDE] = record_stride
        self.S = S
        integral = hist_integral(self.HT, self.HY, self.HFM, self.HFP, 0, m, -params.tau, 0.0, 1)
        if w1_0 is not None and invariant is not None:
            raise ParameterError("invariant", invariant, "None when w1_0 is given")
        if w1_0 is not None:
            w1 = check_finite("w1_0", w1_0)
        else:
            w1 = (check_finite("invariant", invariant) if invariant is not None else 0.0) - integral
        self.HY[:m, 0] = w1  # w1 is not delayed in (27)-(28); its history is not used
        w2 = y[-1]
        w2d = y[0]
        mode = K.initial_mode(S[K.S_METHOD], w1, w2, w2d, self.P)
        S[K.S_MODE] = mode
        f1, f2 = K.field(mode, w1, w2, w2d, self.P)
        self.HFP[m - 1] = (f1, f2)
        self.HFM[m - 1, 0] = f1
        self.FS = np.zeros(K.N_FS)
        S[K.S_NBP] = 0
        for tb in np.concatenate([nodes.breaks() + params.tau, [params.tau]]):
            K.push_breaking_point(self.FS, S, float(tb), 1)
        self.OUT = np.zeros((_OUT_CHUNK if record_stride else 4, K.OUT_COLS))
        self.EV = np.zeros((_EV_CHUNK, K.EV_COLS))
        self._chunks: list[np.ndarray] = []
        self._ev_chunks: list[np.ndarray] = []
        self.initial_history = (th.copy(), y.copy(), nodes.slope_left.copy(),
                                nodes.slope_right.copy())
        self.invariant0 = w1 + integral
        self.status = K.ST_DONE
        self.wall_time = 0.0
        if record_stride:
            K.record(self.OUT, self.S, self.HT, self.HY, self.HFM, self.HFP, self.FS, self.P,
                     m - 1, mode)

    # -- integration -------------------------------------------------------------------
    @property
    def t(self) -> float:
        return float(self.HT[self.S[K.S_N] - 1])

    @property
    def state(self) -> np.ndarray:
        """Current (w1, w2)."""
        return self.HY[self.S[K.S_N] - 1].copy()

    @property
    def mode(self) -> int:
        return int(self.S[K.S_MODE])

    @property
    def steps(self) -> int:
        return int(self.S[K.S_STEPS])

    @property
    def bounded(self) -> bool:
        return self.status != K.ST_UNBOUNDED

    def advance(self, t_end: float) -> int:
        """Integrate to ``t_end`` (>= current time). Returns the kernel status.

        Stops early, with ``status == ST_UNBOUNDED``, when |w| exceeds the bound.
        """
        t_end = check_finite("t_end", t_end)
        if t_end < self.t - 1e-12 * (1 + abs(self.t)):
            raise ParameterError("t_end", t_end, f">= the current time {self.t:g}")
        if self.status == K.ST_UNBOUNDED:
            return self.status
        t0 = time.perf_counter()
        while True:
            st = K.advance(t_end, self.HT, self.HY, self.HFM, self.HFP, self.OUT, self.EV,
                           self.S, self.FS, self.P)
            if st == K.ST_OUT_FULL:
                self._flush_out()
            elif st == K.ST_EV_FULL:
                self._flush_events()
            elif st == K.ST_HIST_FULL:
                self._grow_history()
            else:
                break
        self.wall_time += time.perf_counter() - t0
        self.status = st
        if st == K.ST_NO_HISTORY:
            raise IntegrationError("a delayed value fell outside the stored history")
        if st == K.ST_ZENO:
            raise IntegrationError(f"Zeno behaviour (repeated events) at t = {self.t:.12g}")
        return st

    # -- invariant ---------------------------------------------------------------------
    def invariant(self) -> float:
        """I(t) = w1(t) + int_{t - tau}^{t} w2, from the live history (exact quadrature)."""
        n = int(self.S[K.S_N])
        t = self.t
        integral = hist_integral(self.HT, self.HY, self.HFM, self.HFP, 0, n,
                                 t - self.params.tau, t, 1)
        return float(self.HY[n - 1, 0] + integral)

    def trajectory(self):
        from .trajectory import Trajectory

        return Trajectory.from_integrator(self)


_HIST_BYTES = 8 * (4 * 7 + 5) + 16  # per node of tau/h: 4x capacity of 7 columns, tabulation
_NODE_BYTES = 8 * K.OUT_COLS * 2  # per kept node: the record and the trajectory's copy


def check_history(params: AxialParams, options: MethodOptions) -> None:
    """Refuse a delay history beyond the memory budget (about tau/h nodes of 0.5 kB)."""
    h = min(options.h, 0.5 * params.tau)
    need = _HIST_BYTES * (params.tau / h + 64)
    limit = budget.memory_limit()
    if need <= limit:
        return
    ratio = limit / _HIST_BYTES - 64  # largest tau/h
    why = (f"the delay history holds tau/h = {params.tau / h:.3g} steps, "
           f"{budget.human_bytes(need)}; the limit is {budget.human_bytes(limit)}")
    if options.h < MethodOptions.h and params.tau / MethodOptions.h <= ratio:
        raise budget.refuse("h", options.h, f">= {params.tau / ratio:.3g} at tau = "
                            f"{params.tau:g}", why)
    raise budget.refuse("tau", params.tau, f"<= {ratio * h:.3g} at h = {h:g}", why)


_SMOOTH_COST = 6.0  # cost of a boundary-layer step of the smoothing against a plain step


def _layer_steps(params: AxialParams, options: MethodOptions, t_end: float) -> float:
    """Steps in the smoothing's boundary layer |w2 + v0| ~ 1/eps: there the step follows
    1.5/stiffness, stiffness ~ lambda eps/pi, for up to about half of the time (an upper
    estimate: measured 6.4e5 steps per sliding time unit at eps = 1e6, lambda = 10)."""
    if options.method != "smooth":
        return 0.0
    return 0.5 * t_end * params.lambda_ * options.eps / (1.5 * math.pi)


def estimate_steps(params: AxialParams, options: MethodOptions, t_end: float) -> float:
    """Upper estimate of the RK4 steps to t_end (the smoothing's boundary layer included)."""
    h = min(options.h, 0.5 * params.tau)
    return t_end / h + _layer_steps(params, options, t_end)


def check_work(params: AxialParams, options: MethodOptions, t_end: float,
               t_end_name: str = "t_end") -> float:
    """Refuse a run estimated beyond the step budget, naming h, eps or t_end; the estimate.

    Boundary-layer steps of the smoothing cost about 6 plain ones (event location at every
    step), so they count 6 times against the limit."""
    steps = estimate_steps(params, options, t_end)
    limit = budget.step_limit()
    h = min(options.h, 0.5 * params.tau)
    layer = _layer_steps(params, options, t_end)
    if t_end / h + (_SMOOTH_COST - 1.0) * layer <= limit:
        return steps
    why = f"about {steps:.3g} integration steps; the limit is {limit:.3g}"
    if layer > t_end / h:
        eps_max = options.eps * (limit - t_end / h) / (_SMOOTH_COST * layer)
        if eps_max > 0:
            why = (f"the smoothing's boundary layer needs about {layer:.3g} small steps; the "
                   f"limit is {limit / _SMOOTH_COST:.3g}")
            raise budget.refuse("eps", options.eps, f"<= {eps_max:.3g} for {t_end_name} = "
                                f"{t_end:g}", why)
    if options.h < MethodOptions.h and t_end / MethodOptions.h <= limit:
        raise budget.refuse("h", options.h, f">= {t_end / limit:.3g} for {t_end_name} = "
                            f"{t_end:g}", why)
    raise budget.refuse(t_end_name, t_end, f"<= {t_end * limit / steps:.3g} at h = {h:g}",
                        why)


def advance_with_progress(integ, t_end: float, steps: float, desc: str = "axial") -> int:
    """``integ.advance(t_end)``, in pieces under a progress bar when the run is long."""
    if steps < budget.PROGRESS_STEPS:
        return integ.advance(t_end)
    bar = budget.progress_bar(t_end - integ.t, desc)
    pieces = 200
    t0 = integ.t
    st = K.ST_DONE
    try:
        for i in range(1, pieces + 1):
            t = t0 + (t_end - t0) * i / pieces if i < pieces else t_end
            before = integ.t
            st = integ.advance(t)
            if bar is not None:
                bar.update(integ.t - before)
            if st == K.ST_UNBOUNDED:
                break
    finally:
        if bar is not None:
            bar.close()
    return st


def default_keep_nodes() -> int:
    """Default cap of the kept nodes of an axial record (budget.KEEP_BYTES)."""
    return budget.keep_nodes(_NODE_BYTES)


def simulate(params: AxialParams, options: MethodOptions | None = None, t_end: float = 200.0,
             history: History = None, w1_0: float | None = None, record_stride: int = 1,
             invariant: float | None = None, keep: float | None = None,
             keep_nodes: int | None = None):
    """Integrate (27)-(28) on [0, t_end]; return the :class:`~.trajectory.Trajectory`.

    keep, keep_nodes: what is kept of the record (None: everything), see AxialIntegrator.
    """
    t_end = check_finite("t_end", t_end)
    if not 0.0 < t_end <= 1e7:
        raise ParameterError("t_end", t_end, "in (0, 1e7]")
    options = options or MethodOptions()
    steps = check_work(params, options, t_end)
    integ = AxialIntegrator(params, options, history, w1_0, record_stride, invariant=invariant,
                            keep=keep, keep_nodes=keep_nodes)
    advance_with_progress(integ, t_end, steps)
    return integ.trajectory()
