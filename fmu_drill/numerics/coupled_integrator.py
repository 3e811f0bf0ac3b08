"""Resumable integrator of the coupled model (8)-(11): the Python side of :mod:`.coupled_kernel`.

``CoupledIntegrator`` owns every buffer the kernel works on (bounded delay history, output,
events, integer and float state, parameter and input vector) and nothing else, so its whole
state is copied, restored and serialized exactly (a restored copy reproduces ``advance`` bit
for bit). Without numba (``FMU_DRILL_NO_NUMBA=1``, as inside the FMUs) the kernel runs as plain
Python on memoryviews of the same buffers, which index several times faster than arrays.
:meth:`CoupledIntegrator.use_kernel` swaps in another compiled ``advance`` with the same
signature (the ahead-of-time compiled one of :mod:`.coupled_aot`, used by the DrillBit FMU).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass

import numpy as np

from ..errors import NumericalError, ParameterError, check_finite, check_positive
from ..jit import ENABLED as NUMBA
from ..physics.coupled import DimParams
from ..physics.laws import law_of
from ..physics.laws.base import P_HMAX, P_OMTOP, P_WIN, complete
from ..ranges import FRICTIONS
from . import budget
from . import coupled_model as K
from .buffers import BufferedKernelDriver, IntegratorState

METHODS = {name: code for code, name in enumerate(FRICTIONS)}  # the kernel codes

_OUT_CHUNK = 1 << 14
_EV_CHUNK = 1 << 10



@dataclass(frozen=True)
class HistoryNodes:
    """A delay history given on its nodes, loaded as it is (no tabulation).

    s (k,): node times, increasing, s[-1] = 0 the start; y (k, 4): (u, u', phi, phi') at the
    nodes; fm, fp (k, 4): their left and right derivatives (u', u'', phi', phi''), different
    at a kink. The history is the cubic Hermite interpolant of these, exactly as the
    integrator stores its own history, so a piecewise cubic (e.g. a spline) given on its
    knots is reproduced exactly. The surface rho is the bit path u (on bottom throughout).
    ``breaks``: times of derivative jumps inside the history (the events of the solution it
    was sampled from), queued as breaking points of level 1 (so the integrator steps on the
    delayed crossings of these kinks); t = 0 always is one. The last node's right
    derivatives are replaced by the field at the start (:meth:`CoupledIntegrator.restart`).
    """

    s: np.ndarray
    y: np.ndarray
    fm: np.ndarray
    fp: np.ndarray
    breaks: tuple = ()

    def check(self, p: DimParams) -> None:
        s = np.asarray(self.s, dtype=float)
        k = s.size
        shapes = [np.shape(a) for a in (self.y, self.fm, self.fp)]
        if k < 2 or s[-1] != 0.0 or np.any(np.diff(s) <= 0.0):
            raise ParameterError("history nodes", f"{k} times ending at {s[-1] if k else None}",
                                 "at least 2 increasing times ending at 0")
        if any(sh != (k, 4) for sh in shapes):
            raise ParameterError("history nodes", shapes, f"arrays of shape ({k}, 4)")
        if not all(np.all(np.isfinite(a)) for a in (s, self.y, self.fm, self.fp)):
            raise ParameterError("history nodes", "non-finite values", "finite values")
        # the bit never turns backwards: the angle theta = omega0 s + phi of the nodes does
        # not decrease (but by the finite-difference steps of a shooting, 1e-7), nor the
        # slopes but by an interpolation error (a
        # spline's at the edge of a stuck stretch: ~1e-3 omega0 on the shooting's meshes)
        theta = p.omega0 * s + np.asarray(self.y)[:, 2]
        if (np.any(np.diff(theta) < -1e-6 * (1.0 + np.abs(theta[1:])))
                or np.any(p.omega0 + np.asarray(self.y)[:, 3] < -1e-2 * p.omega0)):
            raise ParameterError("history", "phi' < -omega0",
                                 "a history in which the bit never turns backwards")


History = Callable[[np.ndarray], tuple] | HistoryNodes | None


class IntegrationError(NumericalError):
    """The integration cannot continue (no root of (10), Zeno behaviour)."""


@dataclass(frozen=True)
class CoupledOptions:
    """Friction treatment and numerical settings of the coupled integrator.

    method: 'filippov' (exact sliding on u' + v0 = 0), 'switch' (stick band of half-width
    eta in w2 = u'/sqrt(n psi) units, relaxation time tau_s) or 'smooth' (arctan (30) with
    slope eps on w2). h: nominal RK4 step (dimensionless time tau); None picks
    :func:`default_step`. frozen: tau_n = tau_n0 and no stick or lift-off, i.e. equation (8)
    with a constant delay (MODEL.md section 3).
    """

    method: str = "filippov"
    h: float | None = None
    eps: float = 1e3
    eta: float = 1e-4
    tau_s: float = 1e-3
    frozen: bool = False

    def __post_init__(self):
        if self.method not in METHODS:
            raise ParameterError("method", self.method, "one of " + ", ".join(METHODS))
        if self.h is not None:
            check_positive("h", self.h)
            if self.h > 1.0:
                raise ParameterError("h", self.h, "in (0, 1] (dimensionless time)")
        check_positive("eps", self.eps)
        check_positive("eta", self.eta)
        check_positive("tau_s", self.tau_s)


def default_step(p) -> float:
    """The law's default step (RGD: about 60 steps per axial period 2 pi/sqrt(n psi), and at
    most tau_n0/8 and 0.02)."""
    return law_of(p).default_step(p)


def default_history(p, axial: float = 0.1, torsional: float = 0.05) -> Callable:
    """The law's default history s -> (u, u', phi, phi') on s <= 0 (RGD: steady drilling
    perturbed by sines: u' = axial v0 cos(w_a s), phi' = torsional omega0 cos(s), w_a =
    sqrt(n psi))."""
    return law_of(p).default_history(p, axial, torsional)


def steady_history(s):
    """Exact steady drilling: u = phi = 0."""
    z = np.zeros_like(np.asarray(s, dtype=float))
    return z, z, z, z


def tabulate(history: History, p: DimParams, h: float, span: float):
    """Nodes s on [-span, 0] and (u, u', phi, phi', u'', phi'') from a callable history.

    The second derivatives (slopes of u', phi') come from centred differences.
    """
    m = max(8, math.ceil(span / h - 1e-9))
    s = np.linspace(-span, 0.0, m + 1)

    def ev(x):
        try:
            out = history(x)
            arr = np.array([np.broadcast_to(np.asarray(c, dtype=float), x.shape) for c in out])
        except Exception as exc:  # noqa: BLE001 - user code: report it as bad input
            raise ParameterError("history", history,
                                 f"a callable s -> (u, u', phi, phi') on s <= 0 ({exc})") from None
        if arr.shape != (4,) + x.shape:
            raise ParameterError("history", f"{arr.shape[0]} components",
                                 "4 components (u, u', phi, phi')")
        return arr

    y = ev(s)
    d = 1e-6 * max(1.0, span)
    acc = (ev(s + d)[[1, 3]] - ev(s - d)[[1, 3]]) / (2 * d)
    if not (np.all(np.isfinite(y)) and np.all(np.isfinite(acc))):
        raise ParameterError("history", "non-finite values", "finite values on [-span, 0]")
    if np.any(p.omega0 + y[3] < 0.0):
        raise ParameterError("history", "phi' < -omega0",
                             "a history in which the bit never turns backwards (phi' >= -omega0)")
    return s, y, acc


CoupledState = IntegratorState  # a complete snapshot (deep copy) of a CoupledIntegrator


class CoupledIntegrator(BufferedKernelDriver):
    """Integrator of (8)-(11) with stick phase, bit bouncing and a bounded dense history.

    params: :class:`DimParams`; options: :class:`CoupledOptions`; history: callable s -> (u,
    u', phi, phi') on [-span, 0] (None: :func:`default_history`; :func:`steady_history` for
    exact steady drilling); record_stride: record every k-th node (0: none, as in the FMU;
    events and mode changes are always recorded when recording); bound: |state| beyond which
    the run is declared unbounded; span: length of the initial history (default 3 tau_n0);
    keep, keep_nodes: trailing window (time units) and cap of the nodes kept of the record
    (None: everything), see :meth:`~.buffers.BufferedKernelDriver.set_keep`. A delay history
    beyond the memory budget (:mod:`.budget`) is refused before it is allocated.
    """

    _STATE = ("HT", "HY", "HFM", "HFP", "OUT", "EV", "S", "FS", "P")
    _K = K
    _ERROR = IntegrationError

    def __init__(self, params, options: CoupledOptions | None = None,
                 history: History = None, record_stride: int = 1, bound: float | None = None,
                 span: float | None = None, keep: float | None = None,
                 keep_nodes: int | None = None):
        self.law = law = law_of(params)
        if not isinstance(params, law.dim_class):
            raise ParameterError("params", type(params).__name__,
                                 f"the dimensionless parameters of the {law.name} law "
                                 f"({law.dim_class.__name__})")
        self.params = p = params
        self.options = o = options or CoupledOptions()
        if o.method not in law.methods:
            raise ParameterError("method", o.method, f"one of {', '.join(law.methods)} (the "
                                 f"treatments the {law.name} law supports)")
        self.K = G = K.instance(law)
        if record_stride < 0 or int(record_stride) != record_stride:
            raise ParameterError("record_stride", record_stride, "an integer >= 0")
        h = o.h if o.h is not None else default_step(p)
        if bound is None:
            bound = law.default_bound(p)
        span = 3.0 * p.tau_n0 if span is None else check_positive("span", span)
        self.set_keep(keep, keep_nodes)
        check_history(p, o, h, span)
        self.h = h
        self.P = complete(law.param_vector(p, h, bound, o.eps, o.eta, o.tau_s, o.frozen))
        if isinstance(history, HistoryNodes):
            history.check(p)
            s = np.asarray(history.s, dtype=float)
            y = np.asarray(history.y, dtype=float).T
            fm = np.asarray(history.fm, dtype=float).T
            fp = np.asarray(history.fp, dtype=float).T
            breaks = sorted(float(b) for b in history.breaks if s[0] < b < 0.0)
        else:
            s, y, acc = tabulate(history if history is not None else default_history(p), p, h,
                                 span)
            fm = fp = np.vstack([y[1], acc[0], y[3], acc[1]])
            breaks = []
        m = s.size
        cap = max(1024, 8 * m + 64)  # room for ~7 delay spans between compactions
        self.HT = np.zeros(cap)
        self.HY = np.zeros((cap, K.NC))
        self.HFM = np.zeros((cap, K.NC))
        self.HFP = np.zeros((cap, K.NC))
        self.HT[:m] = s
        for c, v in ((K.C_U, y[0]), (K.C_UP, y[1]), (K.C_PHI, y[2]), (K.C_PHIP, y[3]),
                     (K.C_RHO, y[0])):
            self.HY[:m, c] = v
        for F, d in ((self.HFM, fm), (self.HFP, fp)):
            F[:m, K.C_U] = d[0]
            F[:m, K.C_UP] = d[1]
            F[:m, K.C_PHI] = d[2]
            F[:m, K.C_PHIP] = d[3]
            F[:m, K.C_RHO] = d[0]
        self.S = np.zeros(K.N_SINT, dtype=np.int64)
        self.S[K.S_N] = m
        self.S[K.S_METHOD] = METHODS[o.method]
        self.S[K.S_STRIDE] = record_stride
        self.FS = np.zeros(K.N_FS)
        self.OUT = np.zeros((_OUT_CHUNK if record_stride else 4, K.OUT_COLS))
        self.EV = np.zeros((_EV_CHUNK, K.EV_COLS))
        self._chunks: list[np.ndarray] = []
        self._ev_chunks: list[np.ndarray] = []
        self.initial_history = (s.copy(), y.copy(), fp[[1, 3]].copy())
        self.status = K.ST_DONE
        self.wall_time = 0.0
        self._kernel: Callable | None = None
        self._set_weight: Callable = G.set_weight
        self._bind()
        if not math.isfinite(self.restart()):
            raise ParameterError("span", float(-s[0]), "long enough that theta(0) - 2 pi/n "
                                 "lies in the initial history (no root of (10))")
        # the kinks inside a given history (its events) and its last node, which carries the
        # first derivative jump (its right derivatives come from the field), are breaking
        # points of the delay, like every event; they are queued in time (= angle) order
        x_delayed = K.delayed_phase_of(0.0, float(self.HY[m - 1, K.C_PHI]), self.P)
        for b in breaks if G.BREAKING_POINTS else ():
            xb = K.phase_of(b, float(np.interp(b, s, y[2])), self.P)
            if xb > x_delayed:  # kinks the delayed time has not passed yet
                G.push_breaking_point(self.FS, self.S, xb, 1)
        if G.BREAKING_POINTS:
            G.push_breaking_point(self.FS, self.S,
                                  K.phase_of(0.0, float(self.HY[m - 1, K.C_PHI]), self.P), 1)
        if record_stride:
            K.record(self.OUT, self.S, self.HT, self.HY, self.HFM, self.HFP, self.FS, self.P,
                     m - 1, self.mode)

    def restart(self, mode: int | None = None) -> float:
        """Re-derive the start of the integration from the stored history: the delay (10),
        the depth D and the mode at the last node (``mode``, or the one the state implies:
        stuck when the bit does not turn, sliding when u' + v0 = 0 and the depth admits it,
        ...), and the node's right derivatives (u' and phi' of its state, the accelerations
        of that mode). The one definition of "start from this history", used by the
        constructor and by whoever edits the stored history in place (the finite-difference
        monodromy, the shooting period map). Returns sigma (nan: no root of (10))."""
        n = int(self.S[K.S_N]) - 1
        row = self.HY[n]
        u0, up0, phi0, phit0 = (float(row[c]) for c in (K.C_U, K.C_UP, K.C_PHI, K.C_PHIT))
        phip0 = float(row[K.C_PHIP])
        _, _, D, sig = self.evaluate(0, float(self.HT[n]), u0, up0, phip0, phi0, phit0)
        if not math.isfinite(sig):
            return sig
        if mode is None:
            mode = self.K.initial_mode(self.S[K.S_METHOD], up0, phip0, D, self.P)
            if self.K.L.held(mode) == 1:  # held on bottom: the bit does not move axially
                up0 = -self.params.v0
                self.HY[n, K.C_UP] = up0
        self.S[K.S_MODE] = mode
        a, b = self.K.L.accelerations(mode, up0, phip0, phi0, phit0, D, self.P)
        self.HFP[n, K.C_U] = up0
        self.HFP[n, K.C_UP] = a
        self.HFP[n, K.C_PHI] = phip0
        self.HFP[n, K.C_PHIP] = b
        if not self.K.L.off_bottom(mode):
            self.HFP[n, K.C_RHO] = up0
        self.FS[K.FS_SIG] = sig
        self.FS[K.FS_TAUN] = float(self.HT[n]) - sig
        self.FS[K.FS_D] = D
        return sig

    def _bind(self):
        arrs = tuple(getattr(self, k) for k in ("HT", "HY", "HFM", "HFP", "OUT", "EV", "S",
                                                 "FS", "P"))
        compiled = NUMBA or self._kernel is not None
        self._args = arrs if compiled else tuple(memoryview(a) for a in arrs)

    @property
    def buffers(self) -> tuple:
        """The kernel's buffers (HT, HY, HFM, HFP, OUT, EV, S, FS, P) as its ``advance`` takes
        them now (memoryviews for the pure-Python kernel); a grown history or a restored state
        replaces them, so take them at each call."""
        return self._args

    def use_kernel(self, advance: Callable | None = None,
                   set_weight: Callable | None = None) -> None:
        """Run ``advance`` instead of ``coupled_kernel.advance`` (None: back to it), and
        ``set_weight`` instead of ``coupled_kernel.set_weight`` (None: that one).

        ``advance`` must have the kernel's signature and in-place semantics on C-contiguous
        arrays, e.g. :func:`.coupled_aot.load`'s ahead-of-time compiled one (of the same law);
        it is compiled from the same source, so results agree bit for bit
        (tests/test_fmu_aot.py). The choice belongs to this instance and is not part of its
        state.
        """
        self._kernel = advance
        self._set_weight = self.K.set_weight if set_weight is None else set_weight
        self._bind()

    # -- inputs --------------------------------------------------------------------------
    def evaluate(self, mode: int, t: float, u: float, up: float, phip: float, phi: float,
                 phit: float):
        """(u'', phi'', D, sigma) of the kernel's ``evaluate`` at a state, with this
        integrator's history and parameters."""
        a = self._args
        return self.K.evaluate(mode, t, u, up, phip, phi, phit, *a[:4], a[6], a[8])

    def set_top_speed(self, omega_top: float) -> None:
        """Dimensionless top angular velocity Omega_top t* (zero-order hold over the next
        advance); the default is omega0."""
        self.P[P_OMTOP] = check_finite("omega_top", omega_top)

    def set_weight(self, w_in: float) -> None:
        """Extra weight on bit (W - W0)/(n a zeta eps L*), held like the top speed."""
        w_in = check_finite("w_in", w_in)
        if w_in != self.P[P_WIN]:  # (the kernel's own test, without the call)
            self._set_weight(w_in, self.HT, self.HY, self.HFP, self.S, self.FS, self.P)

    # -- integration ---------------------------------------------------------------------
    @property
    def t(self) -> float:
        return float(self.HT[self.S[K.S_N] - 1])

    @property
    def steps(self) -> int:
        return int(self.S[K.S_STEPS])

    @property
    def mode(self) -> int:
        return int(self.S[K.S_MODE])

    @property
    def state(self) -> np.ndarray:
        """Current (u, u', phi, phi', phi_top)."""
        row = self.HY[self.S[K.S_N] - 1]
        return row[[K.C_U, K.C_UP, K.C_PHI, K.C_PHIP, K.C_PHIT]].copy()

    @property
    def tau_n(self) -> float:
        return float(self.FS[K.FS_TAUN])

    @property
    def depth_offset(self) -> float:
        """D = delta - delta0 at the current node (perturbed depth of cut over L*)."""
        return float(self.FS[K.FS_D])

    @property
    def acceleration(self) -> tuple[float, float]:
        """(u'', phi'') leaving the current node."""
        n = self.S[K.S_N] - 1
        return float(self.HFP[n, K.C_UP]), float(self.HFP[n, K.C_PHIP])

    @property
    def bounded(self) -> bool:
        return self.status != K.ST_UNBOUNDED

    def advance(self, t_end: float) -> int:
        """Integrate to ``t_end`` (>= t). Returns the kernel status (``ST_UNBOUNDED`` stops)."""
        t_end = float(t_end)
        if not math.isfinite(t_end):
            raise ParameterError("t_end", t_end, "a finite time")
        if self.status == K.ST_UNBOUNDED:
            return self.status
        t0 = time.perf_counter()
        adv = self._kernel or self.K.advance
        st = adv(t_end, *self._args)
        while st in (K.ST_OUT_FULL, K.ST_EV_FULL, K.ST_HIST_FULL):
            if st == K.ST_OUT_FULL:
                self._flush_out()
            elif st == K.ST_EV_FULL:
                self._flush_events()
            else:
                self._grow_history()
            st = adv(t_end, *self._args)
        self.wall_time += time.perf_counter() - t0
        self.status = st
        if st == K.ST_NO_ROOT:
            raise IntegrationError(
                f"no root of (10) Phi(t) - Phi(t - t_n) = 2 pi/n at t = {self.t:.12g}: the "
                "bit angle 2 pi/n back lies outside the stored history")
        if st == K.ST_ZENO:
            raise IntegrationError(f"Zeno behaviour (repeated events) at t = {self.t:.12g}")
        return st

    def set_max_step(self, h_max: float) -> None:
        """Cap the step below the grid step h (e.g. for a short communication step)."""
        self.P[P_HMAX] = min(check_positive("h_max", h_max), self.h)

    def trajectory(self):
        from .coupled_trajectory import CoupledTrajectory

        return CoupledTrajectory.from_integrator(self)

    def options_dict(self) -> dict:
        d = asdict(self.options)
        d["h"] = self.h
        return d


_HIST_BYTES = 8 * (1 + 3 * K.NC) * 8 + 80  # per node of span/h: 8x capacity, tabulation
NODE_BYTES = 8 * K.OUT_COLS * 2  # per kept node: the record and the trajectory's copy


def min_step(p: DimParams, span: float | None = None) -> float:
    """Smallest step (dimensionless) whose delay history fits the memory budget."""
    span = 3.0 * p.tau_n0 if span is None else span
    return span / max(budget.memory_limit() / _HIST_BYTES - 64, 1.0)


def check_history(p: DimParams, o: CoupledOptions, h: float, span: float) -> None:
    """Refuse an initial delay history beyond the memory budget (span/h nodes of ~1.3 kB)."""
    need = _HIST_BYTES * (span / h + 64)
    limit = budget.memory_limit()
    if need <= limit:
        return
    h_min = min_step(p, span)
    why = (f"the delay history holds {span / h:.3g} steps, {budget.human_bytes(need)}; the "
           f"limit is {budget.human_bytes(limit)}")
    if o.h is not None:
        raise budget.refuse("h", o.h, f">= {h_min:.3g} for these parameters", why)
    raise budget.refuse("parameters", p.to_dict(), "a set whose delay tau_n0 = 2 pi/(n "
                        f"omega0) is at most {limit / _HIST_BYTES * h / 3:.3g}", why)


def check_work(h: float, t_end: float, options: CoupledOptions | None = None,
               t_end_name: str = "t_end") -> float:
    """Refuse a run estimated beyond the step budget (naming h or t_end); the estimate."""
    steps = t_end / h
    limit = budget.step_limit()
    if steps <= limit:
        return steps
    why = f"about {steps:.3g} integration steps; the limit is {limit:.3g}"
    if options is not None and options.h is not None:
        raise budget.refuse("h", options.h, f">= {t_end / limit:.3g} for {t_end_name} = "
                            f"{t_end:g}", why)
    raise budget.refuse(t_end_name, t_end, f"<= {limit * h:.3g} at the step h = {h:.3g}", why)


def default_keep_nodes() -> int:
    """Default cap of the kept nodes of a coupled record (budget.KEEP_BYTES)."""
    return budget.keep_nodes(NODE_BYTES)


def simulate(params: DimParams, options: CoupledOptions | None = None, t_end: float = 100.0,
             history: History = None, record_stride: int = 1, progress: bool = False,
             keep: float | None = None, keep_nodes: int | None = None):
    """Integrate (8)-(11) on [0, t_end]; return the :class:`CoupledTrajectory`.

    keep, keep_nodes: what is kept of the record (None: everything), see CoupledIntegrator.
    """
    t_end = check_finite("t_end", t_end)
    if not 0.0 < t_end <= 1e7:
        raise ParameterError("t_end", t_end, "in (0, 1e7]")
    integ = CoupledIntegrator(params, options, history, record_stride, keep=keep,
                              keep_nodes=keep_nodes)
    check_work(integ.h, t_end, integ.options)
    if progress:
        from tqdm import tqdm

        chunks = 50
        with tqdm(total=chunks, desc="coupled", unit="%", leave=False) as bar:
            for i in range(1, chunks + 1):
                if integ.advance(t_end * i / chunks) == K.ST_UNBOUNDED:
                    break
                bar.update(1)
    else:
        integ.advance(t_end)
    return integ.trajectory()
