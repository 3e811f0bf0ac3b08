"""SI facade of the coupled model: the object the DrillBit FMU wraps (coupled-model contract).

Inputs: top-drive angular velocity Omega_top [rad/s] (zero-order hold over each ``advance``)
and optionally the weight on bit W [N] (default W0). Time in seconds. The physics is the
dimensionless integrator :class:`~fmu_drill.numerics.coupled_integrator.CoupledIntegrator`;
this module only converts units (scales of :class:`~fmu_drill.physics.coupled.SIParams`)::

    t = t* tau,  Phi = Omega0 t - T0/C + phi,  Phi_top = Omega0 t + phi_top,
    U = V0 t + L* u,  W = n a zeta eps L* (delta + lambda - g),  T = C n (delta + beta (lambda - g))

with delta = D + delta0 the depth of cut over L* (W = T = 0 off bottom; while stuck the bit
is held: W = the applied weight, T = the string torque).
"""

from __future__ import annotations

import math
import sys
import types

import numpy as np

from ..errors import ParameterError, check_finite
from ..jit import ENABLED as NUMBA
from ..jit import instantiate
from ..physics.coupled import SIParams
from ..physics.laws import law_of
from ..physics.laws.base import P_OMTOP
from . import coupled_model as CM
from .coupled_integrator import (
    CoupledIntegrator,
    CoupledOptions,
    default_history,
    steady_history,
)
from .hermite import hist_find, hist_slope, hist_value
from .sources import source_key

K = None  # the coupled model instance of the law (templates below; see rows)
L = None  # the law's kernel module

OUTPUT_UNITS = {
    "omega_bit": "rad/s", "torque_string": "N m", "torque_bit": "N m", "wob": "N",
    "depth_of_cut": "m", "rop": "m/s", "depth": "m", "t_n": "s", "stuck": "1",
    "off_bottom": "1", "phi_bit": "rad", "phi_top": "rad", "mode": "1", "t_event": "s",
    "n_events": "1",
}

N_OUT = len(OUTPUT_UNITS)
O_TEVENT = tuple(OUTPUT_UNITS).index("t_event")
# SI scales of output_row and step_row (one array per model; SC_WOB is the held weight [N])
(SC_TS, SC_L, SC_V0, SC_T0, SC_C, SC_OM0SI, SC_WSC, SC_W0, SC_WOB, SC_OM0, SC_DELTA0,
 SC_T0C) = range(12)
N_SC = 12
ST_BAD_OUTPUT = -1  # step_row: the step is done but an output is not finite


def output_row_t(HT, HY, FS, S, EV, P, SC, V, lo):
    """The outputs of :data:`OUTPUT_UNITS` at the integrator's current node, SI, into
    ``V[lo:lo + N_OUT]``; returns how many are not finite. The one definition of the output
    expressions (module docstring): :meth:`DrillBitModel.output_values`, the DrillBit FMU's
    compiled step (:func:`step_row`) and the fused drilling-system loop call it.

    ``t_event`` comes from the events still in EV (-1 when it holds none: the caller then looks
    in the flushed ones, :meth:`DrillBitModel._last_event_time`).
    """
    ts = SC[SC_TS]
    Ls = SC[SC_L]  # (L is the law)
    V0 = SC[SC_V0]
    C = SC[SC_C]
    Om0 = SC[SC_OM0SI]
    n = S[K.S_N] - 1
    u = HY[n, K.C_U]
    up = HY[n, K.C_UP]
    phi = HY[n, K.C_PHI]
    phip = HY[n, K.C_PHIP]
    phit = HY[n, K.C_PHIT]
    t = HT[n] * ts
    D = FS[K.FS_D]
    mode = S[K.S_MODE]
    torque_string = SC[SC_T0] + C * (phit - phi)
    if L.held(mode) == 1:  # held bit: exactly the applied weight and the string torque
        wob = SC[SC_WOB]
        torque_bit = torque_string
    else:
        wob, torque_bit = L.bit_forces(mode, up, phip, D, phi, phit, P)
        wob *= SC[SC_WSC]
        torque_bit *= C
    off = L.off_bottom(mode)
    V[lo] = (SC[SC_OM0] + phip) / ts
    V[lo + 1] = torque_string
    V[lo + 2] = torque_bit
    V[lo + 3] = wob
    V[lo + 4] = Ls * (D + SC[SC_DELTA0])
    V[lo + 5] = V0 + Ls / ts * up
    V[lo + 6] = V0 * t + Ls * u
    V[lo + 7] = FS[K.FS_TAUN] * ts
    V[lo + 8] = 1.0 if L.held(mode) != 0 else 0.0
    V[lo + 9] = 1.0 if off else 0.0
    V[lo + 10] = Om0 * t - SC[SC_T0C] + phi
    V[lo + 11] = Om0 * t + phit
    V[lo + 12] = float(mode)  # index into the law's mode_names (mode leaving now)
    r = S[K.S_NEV]
    V[lo + 13] = EV[r - 1, 0] * ts if r > 0 else -1.0
    V[lo + 14] = float(S[K.S_NEVTOTAL])
    bad = 0
    for i in range(N_OUT):
        if not math.isfinite(V[lo + i]):
            bad += 1
    return bad


def step_row_t(t_end, omega_top, wob, set_wob, HT, HY, HFM, HFP, OUT, EV, S, FS, P, SC, V,
               lo):
    """One communication step of the DrillBit FMU in one compiled call: the inputs (top speed
    [rad/s]; the weight [N] when ``set_wob``, :meth:`DrillBitModel.set_inputs` without its
    checks, which the caller has made), the kernel to ``t_end`` [s], the outputs into V
    (:func:`output_row`). Returns the kernel status; a status other than ``ST_DONE`` (a buffer
    to flush, an error) leaves the rest to the Python driver, ``ST_BAD_OUTPUT`` reports a
    non-finite output."""
    ts = SC[SC_TS]
    P[P_OMTOP] = omega_top * ts
    if set_wob:
        SC[SC_WOB] = wob
        K.set_weight((wob - SC[SC_W0]) / SC[SC_WSC], HT, HY, HFP, S, FS, P)
    st = K.advance(t_end / ts, HT, HY, HFM, HFP, OUT, EV, S, FS, P)
    if st != K.ST_DONE:
        return st
    if output_row(HT, HY, FS, S, EV, P, SC, V, lo) > 0:  # noqa: F821 (the instance's)
        return ST_BAD_OUTPUT
    return st


_ROWS: dict = {}


def rows(law) -> dict:
    """{"output_row", "step_row"} compiled for ``law`` (templates: ``K`` the coupled model of
    the law, ``L`` its kernel; built once per process)."""
    ns = _ROWS.get(law.name)
    if ns is not None and ns["L"] is law.kernel:
        return ns
    G = CM.instance(law)
    mod = types.ModuleType(f"{__name__}__{G.__name__.rsplit('__', 1)[-1]}")
    sys.modules[mod.__name__] = mod  # (numba's disk cache imports a function's module)
    ns = mod.__dict__
    ns.update({k: v for k, v in globals().items() if not k.startswith("__")})
    ns["__name__"] = mod.__name__
    ns["K"] = G
    ns["L"] = law.kernel
    tag = f"{G.__name__.rsplit('__', 1)[-1]}_" + source_key(
        "numerics/drillbit_model.py", *CM._SOURCES, *CM.law_sources(law))
    for name in ("output_row", "step_row"):
        ns[name] = instantiate(globals()[name + "_t"], ns, tag)
    _ROWS[law.name] = ns
    return ns


def _default_rows():
    from ..physics.laws import get

    return rows(get())


# the default law's (RGD) rows, for the callers that know only it (the fused system loop)
output_row = _default_rows()["output_row"]
step_row = _default_rows()["step_row"]


class DrillBitModel:
    """Drill bit on a torsional string with axial BHA dynamics, in SI units.

    params: :class:`SIParams`; friction in {"filippov", "switch", "smooth"}; h: internal
    step [s] (None: a default resolving the axial period); perturbation: amplitude factor of
    the initial history (0 = exact steady drilling, 1 = :func:`default_history`).

    State x = (Phi, Phi', U, U') = ``state_names`` ("phi_bit", "omega_bit", "depth", "rop");
    the top angle Phi_top and the delay history are internal state (saved by get_state).
    """

    state_names: tuple[str, ...] = ("phi_bit", "omega_bit", "depth", "rop")

    def __init__(self, params, friction: str = "filippov", h: float | None = None,
                 perturbation: float = 0.0):
        self.law = law = law_of(params)
        # whether the bit can leave the rock (the law has off-bottom modes): then a negative
        # weight, the string pulling it up, is a motion, not an error
        self.lifts_off = bool(law.off_bottom_modes)
        if not isinstance(params, law.si_class):
            raise ParameterError("params", type(params).__name__, f"the SI parameters of the "
                                 f"{law.name} law ({law.si_class.__name__})")
        self.params = params
        self.dim = params.to_dimensionless()
        ts = params.t_star
        hd = None
        if h is not None:
            h = check_finite("h", h)
            if not 0.0 < h / ts <= 1.0:
                raise ParameterError("h", h, f"in (0, {ts:.6g}] s (at most t* = sqrt(I/C))")
            hd = h / ts
        perturbation = check_finite("perturbation", perturbation)
        if not 0.0 <= perturbation <= 10.0:
            raise ParameterError("perturbation", perturbation, "in [0, 10]")
        opts = CoupledOptions(method=friction, h=hd)
        hist = steady_history
        if perturbation > 0.0:
            hist = default_history(self.dim, 0.1 * perturbation, 0.05 * perturbation)
        self._integ = CoupledIntegrator(self.dim, opts, history=hist, record_stride=0)
        self._integ.set_keep(keep=1.0)  # events: only the recent ones (state size bounded)
        self._omega_top = params.Omega0
        self._wob = params.W0
        d = self.dim
        p = params
        self._ts = p.t_star  # [s], the time scale (a Python float for the per-step calls)
        self.sc = np.array([p.t_star, p.L_star, p.V0, p.T0, p.C, p.Omega0, p.W_scale, p.W0,
                            p.W0, d.omega0, d.delta0, p.T0 / p.C])  # output_row's SC
        self._row = np.zeros(N_OUT)
        self._row_args = ((self.sc, self._row) if NUMBA else
                          (memoryview(self.sc), memoryview(self._row)))
        self.rows = rows(law)

    # -- inputs and time -----------------------------------------------------------------
    @property
    def integrator(self) -> CoupledIntegrator:
        return self._integ

    @property
    def t(self) -> float:
        """Time [s]."""
        return self._integ.t * self.params.t_star

    @property
    def h(self) -> float:
        """Internal step [s]."""
        return self._integ.h * self.params.t_star

    def set_inputs(self, omega_top: float, wob: float | None = None) -> None:
        """Top-drive speed [rad/s] and weight on bit [N] (None keeps the current value)."""
        p = self.params
        if not math.isfinite(omega_top):
            raise ParameterError("omega_top", omega_top, "a finite angular velocity [rad/s]")
        self._integ.P[P_OMTOP] = omega_top * self._ts
        self._omega_top = omega_top
        if wob is not None:
            wob = check_finite("wob", wob)
            if wob < 0.0 and not self.lifts_off:
                raise ParameterError("wob", wob, f">= 0 N (the {self.law.name} law has no "
                                     "lift-off: its bit cannot leave the rock)")
            self._integ.set_weight((wob - p.W0) / p.W_scale)
            self._wob = self.sc[SC_WOB] = wob

    def set_held_inputs(self, omega_top: float, wob: float | None = None) -> None:
        """Record inputs that :func:`step_row` has already applied to the kernel (checked by
        its caller as :meth:`set_inputs` checks them)."""
        self._omega_top = omega_top
        if wob is not None:
            self._wob = wob

    def last_event_time(self) -> float:
        """Time [s] of the last event (mode change) so far; -1 before the first."""
        return self._last_event_time()

    def advance(self, t_end: float) -> None:
        """Integrate to ``t_end`` [s] (>= t)."""
        ts = self._ts
        it = self._integ
        t = float(it.HT[it.S[CM.S_N] - 1]) * ts
        if not (t_end >= t - 1e-12 * (1.0 + abs(t)) and math.isfinite(t_end)):
            raise ParameterError("t_end", t_end, f"finite and >= the current time {t:.12g} s")
        it.advance(t_end / ts)

    # -- outputs -------------------------------------------------------------------------
    OUTPUT_NAMES = tuple(OUTPUT_UNITS)

    def output_values(self) -> tuple[float, ...]:
        """The outputs in the order of ``OUTPUT_NAMES`` (:func:`output_row`; :meth:`outputs`
        is the same as a dict)."""
        it = self._integ
        row = self._row
        # the integrator's buffers as its kernel takes them (memoryviews in plain Python: they
        # give Python floats, output_row then runs 2x faster than on numpy scalars)
        a = it.buffers
        self.rows["output_row"](a[0], a[1], a[7], a[6], a[5], a[8], *self._row_args, 0)
        if it.S[CM.S_NEV] == 0:
            row[O_TEVENT] = self._last_event_time(0)
        return tuple(row.tolist())

    def _last_event_time(self, r: int | None = None) -> float:
        """Time [s] of the last event (mode change) so far; -1 before the first."""
        it = self._integ
        r = int(it.S[CM.S_NEV]) if r is None else r
        if r:
            return float(it.EV[r - 1, 0]) * self._ts
        if it._ev_chunks:
            return float(it._ev_chunks[-1][-1, 0]) * self._ts
        return -1.0

    def outputs(self) -> dict[str, float]:
        """Outputs with the units of ``OUTPUT_UNITS`` (depth_of_cut < 0: height above rock)."""
        return dict(zip(self.OUTPUT_NAMES, self.output_values(), strict=True))

    @property
    def state(self) -> np.ndarray:
        """x = (Phi [rad], Phi' [rad/s], U [m], U' [m/s])."""
        o = self.outputs()
        return np.array([o["phi_bit"], o["omega_bit"], o["depth"], o["rop"]])

    def jacobian(self) -> dict[str, np.ndarray]:
        """Jacobians at the current point, SI, x = (Phi, Phi', U, U').

        "A" = d xdot/d x, "B" = d xdot/d x(t - t_n), "Bu" = d xdot/d Omega_top (zero: the top
        speed enters only through the top angle, whose column is "B_phi_top" = d xdot/d
        Phi_top), "B_wob" = d xdot/d W; "A_ext"/"B_ext"/"Bu_ext" add Phi_top as a fifth state
        (x_ext = (Phi, Phi', U, U', Phi_top), inputs (Omega_top, W)). Entry (i, j) of "A" is
        exported by the FMU as J_A_i_j (0-based), likewise for the others.
        """
        p = self.params
        it = self._integ
        n = it.S[CM.S_N] - 1
        mode = int(it.S[CM.S_MODE])
        up = float(it.HY[n, CM.C_UP])
        D = float(it.FS[CM.FS_D])
        sig = float(it.FS[CM.FS_SIG])
        nh = int(it.S[CM.S_N])
        k = hist_find(it.HT, 0, nh, 0, sig)
        if k < 0:
            k = max(0, min(nh - 2, 0))
        omega_d = self.dim.omega0 + hist_slope(it.HT, it.HY, it.HFM, it.HFP, k, sig, CM.C_PHI)
        vel_d = self.dim.v0 + hist_slope(it.HT, it.HY, it.HFM, it.HFP, k, sig, CM.C_RHO)
        phip = float(it.HY[n, CM.C_PHIP])
        A, B, Bu = self.law.jacobians(mode, up, phip, D, omega_d, vel_d, it.P)
        ts, L = p.t_star, p.L_star
        # z = (u, u', phi, phi', phi_top) -> x_ext = (Phi, Phi', U, U', Phi_top)
        order = [2, 3, 0, 1, 4]
        scale = np.array([1.0, 1.0 / ts, L, L / ts, 1.0])
        Ae = (scale[:, None] * A[np.ix_(order, order)] / scale[None, :]) / ts
        Be = (scale[:, None] * B[np.ix_(order, order)] / scale[None, :]) / ts
        Bue = scale[:, None] * Bu[order] / ts
        Bue[:, 0] *= ts  # d/d omega_top = t* d/d Omega_top
        Bue[:, 1] /= p.W_scale
        return {"A": Ae[:4, :4], "B": Be[:4, :4], "Bu": np.zeros((4, 1)),
                "B_phi_top": Ae[:4, 4:5], "B_wob": Bue[:4, 1:2], "A_ext": Ae, "B_ext": Be,
                "Bu_ext": Bue}

    # -- the vector field at a probe point (for finite-difference checks) ---------------------
    def delayed_state(self) -> np.ndarray:
        """x(t - t_n) = (Phi~, Phi'~, U~, U'~) in SI; U~ is the rock surface left one blade
        earlier at the current angle (it equals the delayed bit depth while on bottom)."""
        p, d, it = self.params, self.dim, self._integ
        ts, L = p.t_star, p.L_star
        n = int(it.S[CM.S_N])
        sig = float(it.FS[CM.FS_SIG])
        k = hist_find(it.HT, 0, n, 0, sig)
        if k < 0:
            return np.full(4, np.nan)
        phi = hist_value(it.HT, it.HY, it.HFM, it.HFP, k, sig, CM.C_PHI)
        phip = hist_slope(it.HT, it.HY, it.HFM, it.HFP, k, sig, CM.C_PHI)
        rho = hist_value(it.HT, it.HY, it.HFM, it.HFP, k, sig, CM.C_RHO)
        rhop = hist_slope(it.HT, it.HY, it.HFM, it.HFP, k, sig, CM.C_RHO)
        return np.array([p.Omega0 * sig * ts - p.T0 / p.C + phi, (d.omega0 + phip) / ts,
                         p.V0 * sig * ts + L * rho, p.V0 + L / ts * rhop])

    def vector_field(self, x, xd, omega_top: float) -> np.ndarray:
        """xdot = (Phi', Phi'', U', U'') [SI] of the current mode at the state ``x`` with the
        delayed state ``xd`` and the top speed ``omega_top`` [rad/s].

        The delay is solved again from (10) on the stored history, shifted by xd minus
        :meth:`delayed_state` (a uniform shift of the past angle and surface), so that
        central differences of this function reproduce the exported "A", "B" and "Bu",
        delay elimination included. The stored state is left untouched.
        """
        p, d, it = self.params, self.dim, self._integ
        ts, L = p.t_star, p.L_star
        x = np.asarray(x, dtype=float)
        dxd = np.asarray(xd, dtype=float) - self.delayed_state()
        n = int(it.S[CM.S_N]) - 1
        tau = float(it.HT[n])
        t = tau * ts
        u = (x[2] - p.V0 * t) / L
        up = (x[3] - p.V0) * ts / L
        phi = x[0] - (p.Omega0 * t - p.T0 / p.C)
        phip = x[1] * ts - d.omega0
        phit = float(it.HY[n, CM.C_PHIT])
        HY = it.HY.copy()
        HY[:, CM.C_PHI] += dxd[0]
        HY[:, CM.C_RHO] += dxd[2] / L
        S = it.S.copy()
        P = it.P.copy()
        mode = int(it.S[CM.S_MODE])
        upp, phipp, _, _ = it.K.evaluate(mode, tau, u, up, phip, phi, phit, it.HT, HY, it.HFM,
                                         it.HFP, S, P)
        del omega_top  # acts only through the top angle: d xdot/d Omega_top = 0 (see "Bu")
        if it.K.L.held(mode) == 1:
            return np.zeros(4)
        return np.array([(d.omega0 + phip) / ts, phipp / ts**2, p.V0 + L / ts * up,
                         L / ts**2 * upp])

    # -- state ---------------------------------------------------------------------------
    def get_state(self):
        return (self._integ.get_state(), self._omega_top, self._wob)

    def set_state(self, s) -> None:
        st, self._omega_top, self._wob = s
        self.sc[SC_WOB] = self._wob
        self._integ.set_state(st)

    def to_bytes(self) -> bytes:
        head = np.array([self._omega_top, self._wob]).tobytes()
        return head + self._integ.to_bytes()

    def from_bytes(self, b: bytes) -> None:
        self._omega_top, self._wob = (float(v) for v in np.frombuffer(b[:16], dtype=float))
        self.sc[SC_WOB] = self._wob
        self._integ.from_bytes(b[16:])


def field_like_params() -> SIParams:
    """The field-like SI preset (``models/presets/field.toml``)."""
    from ..physics.coupled import load_preset

    p = load_preset("field")
    if not isinstance(p, SIParams):
        raise ParameterError("preset field", type(p).__name__, "an SI preset")
    return p


__all__ = ["DrillBitModel", "OUTPUT_UNITS", "field_like_params", "output_row", "step_row"]
