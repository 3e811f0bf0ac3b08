"""The drilling system in one process: top drive + distributed string + bit-rock model.

    TopDrive.omega_top        -> String.omega_top          [rad/s]
    String.torque_top         -> TopDrive.tau_string       [N m]
    String.omega_bottom       -> DrillBit.omega_top        [rad/s]
    DrillBit.torque_string    -> String.torque_bottom      [N m]

The bit model (:class:`~fmu_drill.numerics.drillbit_model.DrillBitModel`) keeps its own
torsional spring C and inertia I: they are the lowest, lumped part of the BHA. Coupling at a
fixed communication step h, Gauss-Seidel in the order top drive, string, bit (the order of the
two-FMU master): the top drive and the bit output states only, the string has feedthrough, so
the loop has no algebraic loop; after the bit's step the string's top torque is evaluated again
with the new bit torque (it changes it only for a string without cells). With a string of zero
length this is exactly today's top drive + DrillBit system.

Two paths give the same results bit for bit (tests/test_string_system.py):

* step by step (:meth:`DrillingSystem.step_once`, ``run(..., fused=False)``): three Python
  objects per communication step (TopDrive, StringModel, DrillBitModel), as the FMUs do;
* fused (``run``'s default when numba is on): :func:`fused_kernel`, one compiled loop over
  many communication steps that calls the top-drive law
  (:func:`fmu_drill.physics.topdrive.topdrive_step`), the string's CFL-1 step on ring buffers
  (:func:`.string_kernel.ring_steps`: O(sections) per step plus the damping pass) and the bit
  kernel's ``advance`` (:mod:`.coupled_kernel`) on the integrator's own buffers, and records
  every ``record_every``-th step. When the bit kernel stops for its buffers (events full,
  history full) or an error, the loop returns; :meth:`DrillBitModel.advance` finishes that
  communication step's bit advance (flushing, growing, raising as in the step-by-step path)
  and the loop resumes. Numba is never used inside an FMU: the FMUs run the step-by-step
  objects with ``FMU_DRILL_NO_NUMBA=1``.

Metrics (MODEL.md section 7) over the settled part: :func:`drilling_metrics`.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from ..errors import ParameterError, check_positive
from ..jit import ENABLED as NUMBA
from ..jit import njit
from ..physics.coupled import (
    OFF_BOTTOM_MODES,
    P_OMTOP,
    STUCK_MODES,
    SIParams,
)
from ..physics.string import DrillString, StringPreset, load_string_preset
from ..physics.topdrive import CONTROLLERS, TopDrive, TopDriveParams, topdrive_step
from . import coupled_kernel as K
from .drillbit_model import (
    N_OUT,
    SC_C,
    SC_L,
    SC_T0,
    SC_TS,
    SC_V0,
    SC_W0,
    SC_WOB,
    SC_WSC,
    DrillBitModel,
    output_row,
)
from .metrics import fundamental_period
from .string_kernel import (
    BOT_TORQUE,
    BOT_VELOCITY,
    S_OMB,
    S_T,
    TOP_VELOCITY,
    DrillStringModel,
    StringModel,
    modes,
    ring_bottom_a,
    ring_steps,
    ring_to_logical,
    ring_top_b,
)

RECORD = ("omega_top", "tau_motor", "torque_top", "omega_string_bottom", "omega_bit",
          "torque_string", "torque_bit", "wob", "rop", "depth", "mode", "force_bottom",
          "hook_load")
RECORD_UNITS = {"omega_top": "rad/s", "tau_motor": "N m", "torque_top": "N m",
                "omega_string_bottom": "rad/s", "omega_bit": "rad/s", "torque_string": "N m",
                "torque_bit": "N m", "wob": "N", "rop": "m/s", "depth": "m", "mode": "1",
                "force_bottom": "N", "hook_load": "N"}


@dataclass
class SystemResult:
    """Samples at the communication points (t [s], columns of :data:`RECORD`)."""

    t: np.ndarray
    data: dict[str, np.ndarray]
    step: float
    steps: int
    wall_time: float
    units: dict = field(default_factory=lambda: dict(RECORD_UNITS))

    def __getitem__(self, key: str) -> np.ndarray:
        return self.data[key]


def preset_system(preset: str | StringPreset, controller: str = "softspeed",
                  rpm: float | None = None, wob: float | None = None,
                  string: DrillString | None = None, topdrive: dict | None = None):
    """(preset, string, bit SIParams, TopDriveParams) of a string preset: the set-point from
    ``rpm`` [rev/min] (default the preset's), the weight ``wob`` [N] (default the preset's),
    SoftSpeed's f_t defaulting to the string's first mode (top clamped, the bit inertia I at
    the bottom) and the controllers' Z to the top section's impedance; ``string`` replaces the
    preset's string, ``topdrive`` overrides controller settings. The one definition used by
    the in-process system and the three-FMU system."""
    p = load_string_preset(preset) if isinstance(preset, str) else preset
    if controller not in CONTROLLERS:
        raise ParameterError("controller", controller, "one of " + ", ".join(CONTROLLERS))
    string = p.string if string is None else string
    rpm = p.rpm if rpm is None else rpm
    omega = rpm * math.pi / 30.0
    bit = dict(p.bit)
    bit["Omega0"] = omega
    if wob is not None:
        bit["W0"] = wob
    bitp = SIParams(**bit)
    td = dict(p.topdrive)
    td.setdefault("Z", string.sections[0].Z)
    if "f_t" not in td and string.length > 0:
        td["f_t"] = first_mode_hz(string, end_inertia=bitp.I)
    td.update(topdrive or {})
    return p, string, bitp, TopDriveParams(controller=controller, omega_sp=omega, **td)


def run_window(system, t_end: float, record_every: int = 1, keep: float | None = None,
               chunk: float = 10.0) -> SystemResult:
    """Advance ``system`` (a :class:`DrillingSystem`) to ``t_end`` [s] in chunks of about
    ``chunk`` s, keeping every ``record_every``-th point of the trailing ``keep`` seconds
    (None: the whole run): memory stays bounded for any ``t_end``; the states and samples are
    those of one ``run`` (the same steps)."""
    h = system.h
    every = max(1, int(record_every))
    n = int(round((t_end - system.t) / h))
    per = max(every, int(round(chunk / h)) // every * every)  # chunks on the decimation grid
    t_first = -math.inf if keep is None else t_end - keep
    parts, wall, k = [], 0.0, 0
    while k < n:
        kk = min(n, k + per)
        r = system.run(system.t + (kk - k) * h, record_every=every)
        parts.append(r)
        while len(parts) > 1 and parts[1].t[0] <= t_first:
            parts.pop(0)
        wall += r.wall_time
        k = kk
    t = np.concatenate([parts[0].t] + [p.t[1:] for p in parts[1:]])
    data = {c: np.concatenate([parts[0].data[c]] + [p.data[c][1:] for p in parts[1:]])
            for c in parts[0].data}
    first = int(np.searchsorted(t, t_first - 1e-9 * h)) if keep is not None else 0
    return SystemResult(t=t[first:], data={c: v[first:] for c, v in data.items()}, step=h,
                        steps=n, wall_time=wall, units=parts[0].units)


def first_mode_hz(string: DrillString, end_inertia: float = 0.0, cells: int = 400) -> float:
    """First natural frequency [Hz] of the discretised string, top clamped (the drive holds
    the speed), ``end_inertia`` [kg m^2] at the bottom."""
    m = StringModel(string.with_(end_inertia=end_inertia, sections=tuple(
        s.__class__(s.length, s.od, s.id, s.material, 0.0, s.name) for s in string.sections)),
        cells=cells)
    return float(modes(m, 1)[0])


# -- the fused loop ---------------------------------------------------------------------------
# integer state IS of the fused loop: steps done in this run, phase of the current step (0: next
# is the top drive; 1: the bit advance is pending; 2: the bit has advanced), rows recorded,
# bit frozen (its integrator stopped unbounded: it no longer advances, as in the step path)
I_K, I_PHASE, I_ROW, I_FROZEN = range(4)
# float state FX: top torque of the string [N m], string inputs omega_top [rad/s] and
# torque_bottom [N m], the bit's last top-speed input [rad/s], the axial string's bottom
# velocity input [m/s] (the bit's U'), the bit's weight input [N]
F_TAUTOP, F_OMTOP, F_TBOT, F_OMBIT, F_VBOT, F_WOB = range(6)
# the axial string AX (flag and boundary values) of the fused loop: on (1.0) or off, top kind
# (TOP_TORQUE: hook load held, or TOP_VELOCITY), top value [N or m/s], end impedances
# and the buoyed weight of the string [N] (the hook load is it minus the top force)
X_ON, X_TOPKIND, X_TOPVAL, X_Z0, X_ZB, X_WB = range(6)
ST_BAD_WOB = -100  # fused-loop status: the axial string pulls the bit (weight < 0), refused
# top-drive parameters TQ (TopDrive.step's arguments after the state)
(Q_SP, Q_J, Q_JC, Q_KP, Q_KI, Q_TMAX, Q_Z, Q_KZT, Q_FHP) = range(9)
def _make_fused(key: str):
    """The compiled fused loop, its disk cache keyed by ``key`` (a closure variable: numba's
    cache key hashes the closure's values, but not the sources of the functions it calls, so
    without it an edit of the bit kernel or the physics would leave a stale loop cached)."""

    def fused_steps(nsteps, k0, h, every, IS, FX, REC, TT, ctrl, TDX, TQ,
                    A, B, off, cnt, hks, SJ, INA, INB, R, TMP, SS, sub, jb, dt, damped, z0, zb,
                    AX, A2, B2, off2, cnt2, hks2, SJ2, R2, TMP2, SS2, damped2,
                    HT, HY, HFM, HFP, OUT, EV, S, FS, P, BQ, ROW):
        """Communication steps IS[I_K] + 1 .. ``nsteps`` of a run that started after step ``k0``
        (time (k0 + k) h): top drive, string (``sub`` CFL-1 steps of ``dt`` per step), bit,
        Gauss-Seidel as :meth:`DrillingSystem.step_once`; a row of REC (:data:`RECORD`) and TT
        every ``every`` steps. Returns ``ST_DONE`` at the end, or the bit kernel's status when it
        stops (phase 1 kept: the caller finishes that bit advance and sets phase 2).

        TDX: the top-drive state (TopDrive.get_state order), TQ its parameters; A, B: the string's
        invariants (logical layout on entry and on return), SS its scalar state; AX, A2 ... SS2:
        the axial string (AX[X_ON] = 0: off, the bit keeps its weight); HT ... P: the bit
        integrator's buffers; BQ: the bit's SI scales (the SC of
        :func:`.drillbit_model.output_row`), ROW a work row for its outputs. Everything is
        updated in place.
        """
        if len(key) == 0:  # the cache key (see _make_fused); never true
            return -1
        (omega, phi, int_e, hp, tau0_prev, tau_m, accel, td_t) = (
            TDX[0], TDX[1], TDX[2], TDX[3], TDX[4], TDX[5], TDX[6], TDX[7])
        sp, J, jc, kp, ki = TQ[Q_SP], TQ[Q_J], TQ[Q_JC], TQ[Q_KP], TQ[Q_KI]
        tmax, Z, kzt, fhp = TQ[Q_TMAX], TQ[Q_Z], TQ[Q_KZT], TQ[Q_FHP]
        ts = BQ[SC_TS]
        tau_top = FX[F_TAUTOP]
        om_top = FX[F_OMTOP]
        t_bot = FX[F_TBOT]
        om_bit = FX[F_OMBIT]
        v_bot = FX[F_VBOT]
        wob = FX[F_WOB]
        axial = AX[X_ON] != 0.0
        ax_kind = int(AX[X_TOPKIND])
        ax_val = AX[X_TOPVAL]
        za0 = AX[X_Z0]
        zab = AX[X_ZB]
        wsc = BQ[SC_WSC]
        w0 = BQ[SC_W0]
        k = IS[I_K]
        phase = IS[I_PHASE]
        r = IS[I_ROW]
        frozen = IS[I_FROZEN] != 0
        R[:] = 0  # ring offsets per section (the rings start in the logical layout)
        R2[:] = 0
        status = K.ST_DONE
        while k < nsteps:
            t1 = (k0 + k + 1) * h
            if phase == 0:
                omega, phi, int_e, hp, tau0_prev, tau_m, accel = topdrive_step(
                    ctrl, h, tau_top, omega, phi, int_e, hp, tau0_prev, tau_m, accel, sp, J, jc,
                    kp, ki, tmax, Z, kzt, fhp)
                td_t += h
                om_top = omega
                ring_steps(sub, R, A, B, off, cnt, hks, SJ, INA, INB, TOP_VELOCITY, om_top,
                           BOT_TORQUE, t_bot, jb, dt, damped, z0, zb, SS)
                SS[S_T] = t1
                if jb > 0.0:
                    om_bit = SS[S_OMB]
                else:
                    om_bit = ring_bottom_a(R, A, off, cnt) - t_bot / zb
                P[P_OMTOP] = om_bit * ts
                if axial:
                    ring_steps(sub, R2, A2, B2, off2, cnt2, hks2, SJ2, INA, INB, ax_kind,
                               ax_val, BOT_VELOCITY, v_bot, 0.0, dt, damped2, za0, zab, SS2)
                    SS2[S_T] = t1
                    # the weight on bit: the force of the lowest axial cell on the bit
                    wob = zab * (ring_bottom_a(R2, A2, off2, cnt2) - v_bot)
                    if wob < 0.0:  # refused by the bit model (DrillBitModel.set_inputs)
                        status = ST_BAD_WOB
                        break
                    K.set_weight((wob - w0) / wsc, HT, HY, HFP, S, FS, P)
                    BQ[SC_WOB] = wob
                phase = 1
            if phase == 1:
                if not frozen:
                    status = K.advance(t1 / ts, HT, HY, HFM, HFP, OUT, EV, S, FS, P)
                    if status != K.ST_DONE:
                        break
                phase = 2
            # phase 2: the bit torque into the string, the string's new top torque
            n = S[K.S_N] - 1
            t_bot = BQ[SC_T0] + BQ[SC_C] * (HY[n, K.C_PHIT] - HY[n, K.C_PHI])
            v_bot = BQ[SC_V0] + BQ[SC_L] / ts * HY[n, K.C_UP]
            tau_top = z0 * (om_top - ring_top_b(R, B, off))
            k += 1
            phase = 0
            if k % every == 0:
                output_row(HT, HY, FS, S, EV, P, BQ, ROW, 0)
                if jb > 0.0:
                    wsb = SS[S_OMB]
                else:
                    wsb = ring_bottom_a(R, A, off, cnt) - t_bot / zb
                REC[r, 0] = omega
                REC[r, 1] = tau_m
                REC[r, 2] = tau_top
                REC[r, 3] = wsb
                # omega_bit, torque_string, torque_bit, wob, rop, depth, mode
                REC[r, 4] = ROW[0]
                REC[r, 5] = ROW[1]
                REC[r, 6] = ROW[2]
                REC[r, 7] = ROW[3]
                REC[r, 8] = ROW[5]
                REC[r, 9] = ROW[6]
                REC[r, 10] = ROW[12]
                if axial:
                    REC[r, 11] = zab * (ring_bottom_a(R2, A2, off2, cnt2) - v_bot)
                    if ax_kind == TOP_VELOCITY:
                        REC[r, 12] = AX[X_WB] - za0 * (ax_val - ring_top_b(R2, B2, off2))
                    else:
                        REC[r, 12] = AX[X_WB] - ax_val
                else:
                    REC[r, 11] = w0
                    REC[r, 12] = math.nan
                TT[r] = t1
                r += 1
        ring_to_logical(R, A, B, off, cnt, TMP)
        if axial:
            ring_to_logical(R2, A2, B2, off2, cnt2, TMP2)
        TDX[0], TDX[1], TDX[2], TDX[3], TDX[4], TDX[5], TDX[6], TDX[7] = (
            omega, phi, int_e, hp, tau0_prev, tau_m, accel, td_t)
        FX[F_TAUTOP] = tau_top
        FX[F_OMTOP] = om_top
        FX[F_TBOT] = t_bot
        FX[F_OMBIT] = om_bit
        FX[F_VBOT] = v_bot
        FX[F_WOB] = wob
        IS[I_K] = k
        IS[I_PHASE] = phase
        IS[I_ROW] = r
        return status

    return njit(fused_steps)


_FUSED: list = []


def fused_kernel():
    """The compiled fused loop (built on first use; its cache key hashes the kernel sources,
    :func:`.coupled_aot.source_key`)."""
    if not _FUSED:
        from .coupled_aot import source_key

        _FUSED.append(_make_fused(source_key()))
    return _FUSED[0]


class DrillingSystem:
    """Top drive + string + bit, advanced by communication steps of ``step`` [s].

    string_dt: internal step of the string (cell travel time) [s], default = ``step`` (each
    communication step is one exact CFL-1 step); friction, h_bit: the bit model's friction
    law and internal step [s] (None: its default); perturbation: the bit model's initial
    history perturbation (0: steady drilling).
    """

    def __init__(self, string: DrillString, bit: SIParams, topdrive: TopDriveParams,
                 step: float = 1e-3, string_dt: float | None = None,
                 friction: str = "filippov", h_bit: float | None = None,
                 perturbation: float = 0.0, axial: bool = True, hook: str = "load"):
        self.h = check_positive("step", step, "s")
        if not isinstance(bit, SIParams):
            raise ParameterError("bit", type(bit).__name__, "an SIParams")
        self.strings = DrillStringModel(string, dt=string_dt or self.h, hook=hook)
        self.string = self.strings.torsion
        # the axial string (None: the bit keeps the constant weight W0, as before issue 9)
        self.axial = self.strings.axial if axial else None
        self.bit = DrillBitModel(bit, friction=friction, h=h_bit, perturbation=perturbation)
        self.td = TopDrive(topdrive, omega0=bit.Omega0)
        self.bit_params = bit
        self.td_params = topdrive
        # steady drilling: bit torque T0, string twisted to carry it, drive preloaded; axially
        # the string moves at the rate of penetration V0 and carries W0 to the bit
        ob = self.bit.output_values()
        t0 = ob[1]
        self.strings.set_steady(bit.Omega0, t0, bit.V0, bit.W0)
        # the bit's axial velocity now (V0, or off it with a perturbed start), as the FMUs'
        # master passes it before the first step
        self.strings.axial.set_inputs(omega_bottom=ob[5])
        self._tau_top = self.string.output_values()[0]
        self.td.preload(self._tau_top)
        self.t = 0.0
        self.k = 0  # communication steps taken (time = k h, no accumulated round-off)

    @classmethod
    def from_preset(cls, preset: str | StringPreset, controller: str = "softspeed",
                    rpm: float | None = None, wob: float | None = None, step: float = 1e-3,
                    **kw) -> DrillingSystem:
        """The system of a string preset (models/presets/strings); SoftSpeed's f_t defaults to
        the string's first mode (top clamped, the bit inertia I at the bottom) and Z of the
        controllers to the top section's impedance."""
        p, string, bitp, tdp = preset_system(preset, controller, rpm, wob)
        kw.setdefault("h_bit", min(step, bitp.t_star))  # one bit step per communication step
        return cls(string, bitp, tdp, step=step, **kw)

    # -- stepping ----------------------------------------------------------------------
    def step_once(self) -> None:
        """One communication step (Gauss-Seidel: top drive, string, bit)."""
        t1 = (self.k + 1) * self.h
        td, st, ax, bit = self.td, self.string, self.axial, self.bit
        td.step(self.h, self._tau_top)
        st.set_inputs(omega_top=td.omega)
        st.advance(t1)
        if ax is not None:
            ax.advance(t1)
            bit.set_inputs(st.omega_bottom(), ax.torque_bottom_out())
        else:
            bit.set_inputs(st.omega_bottom())
        bit.advance(t1)
        ob = bit.output_values()
        st.set_inputs(torque_bottom=ob[1])
        if ax is not None:
            ax.set_inputs(omega_bottom=ob[5])
        self._tau_top = st.torque_top()
        self.t = t1
        self.k += 1

    @property
    def fusable(self) -> bool:
        """Whether :meth:`run` can take the fused compiled loop: numba on, a string with
        cells, and a communication step that is a whole number of string steps."""
        st = self.string
        if not NUMBA or st.n == 0 or st.top_kind != TOP_VELOCITY:
            return False
        m = round(self.h / st.dt)
        return m >= 1 and abs(m * st.dt - self.h) <= 1e-9 * self.h

    def run(self, t_end: float, record_every: int = 1, fused: bool | None = None
            ) -> SystemResult:
        """Advance to ``t_end`` [s] (a multiple of the step from now), recording every
        ``record_every`` steps (row 0: the state now).

        fused: None takes the fused compiled loop when :attr:`fusable`, else the step-by-step
        one; True requires the fused loop; False the step-by-step one. Both give the same
        results bit for bit.
        """
        n = int(round((t_end - self.t) / self.h))
        if n < 1 or abs(self.t + n * self.h - t_end) > 1e-9 * max(1.0, abs(t_end)):
            raise ParameterError("t_end", t_end, f"the current time plus a positive multiple "
                                 f"of the step {self.h:g} s")
        every = max(1, int(record_every))
        if fused is None:
            fused = self.fusable
        elif fused and not self.fusable:
            raise ParameterError("fused", fused, "False here (the fused loop needs numba, a "
                                 "string with cells and a step that is a multiple of its dt)")
        rows = n // every + 1
        rec = np.zeros((rows, len(RECORD)))
        tt = np.zeros(rows)
        rec[0] = self._row()
        tt[0] = self.t
        if fused:
            return self._run_fused(n, every, rec, tt)
        td, st, ax, bit, h = self.td, self.string, self.axial, self.bit, self.h
        t = self.t
        tau_top = self._tau_top
        k0 = self.k
        w0 = time.perf_counter()
        r = 1
        for k in range(1, n + 1):
            t1 = (k0 + k) * h
            td.step(h, tau_top)
            st.omega_top = td.omega
            st.advance(t1)
            if ax is not None:
                ax.advance(t1)
                bit.set_inputs(st.omega_bottom(), ax.torque_bottom_out())
            else:
                bit.set_inputs(st.omega_bottom())
            bit.advance(t1)
            ob = bit.output_values()
            st.torque_bottom = ob[1]
            if ax is not None:
                ax.omega_bottom_in = ob[5]
            tau_top = st.torque_top()
            t = t1
            if k % every == 0:
                self._tau_top, self.t, self.k = tau_top, t, k0 + k
                rec[r] = self._row(ob)
                tt[r] = t
                r += 1
        self._tau_top, self.t, self.k = tau_top, t, k0 + n
        wall = time.perf_counter() - w0
        data = {c: rec[:r, i].copy() for i, c in enumerate(RECORD)}
        return SystemResult(t=tt[:r], data=data, step=h * every, steps=n, wall_time=wall)

    def _run_fused(self, n: int, every: int, rec: np.ndarray, tt: np.ndarray) -> SystemResult:
        td, st, bit, h = self.td, self.string, self.bit, self.h
        it = bit.integrator
        p = self.td_params
        tdx = np.array(td.get_state(), dtype=float)
        tq = np.array([p.omega_sp, p.J, td.jc, td.kp, td.ki, p.tau_max, p.Z, p.k_zt, p.f_hp])
        bq = bit.sc
        IS = np.array([0, 0, 1, 1 if it.status == K.ST_UNBOUNDED else 0], dtype=np.int64)
        # the bit's top-speed input is set by every step before it is used
        ax = self.axial if self.axial is not None else self.strings.axial
        FX = np.array([self._tau_top, st.omega_top, st.torque_bottom, 0.0, ax.omega_bottom_in,
                       bit._wob])
        AX = np.zeros(6)
        if self.axial is not None and ax.n:
            AX[:] = (1.0, ax.top_kind, ax.omega_top if ax.top_kind == TOP_VELOCITY else
                     ax.torque_top_in, ax.Z[0], ax.Z[-1], self.string.string.buoyed_weight())
        nsec = max(st.section_offsets.size, ax.section_offsets.size)
        work = np.zeros(2 * nsec)
        ring = np.zeros(st.section_offsets.size, dtype=np.int64)
        ring2 = np.zeros(ax.section_offsets.size, dtype=np.int64)
        tmp = np.zeros(int(st.cells_per_section.max()))
        tmp2 = np.zeros(int(ax.cells_per_section.max()) if ax.n else 1)
        sub = int(round(h / st.dt))
        k0 = self.k
        kernel = fused_kernel()
        w0 = time.perf_counter()
        while True:
            status = kernel(
                n, k0, h, every, IS, FX, rec, tt, td.ctrl, tdx, tq,
                st.a, st.b, st.section_offsets, st.cells_per_section, st.section_hk, st.SJ,
                work[:nsec], work[nsec:], ring, tmp, st.S, sub, st.jb, st.dt, st.damped,
                float(st.Z[0]), float(st.Z[-1]),
                AX, ax.a, ax.b, ax.section_offsets, ax.cells_per_section, ax.section_hk, ax.SJ,
                ring2, tmp2, ax.S, ax.damped,
                it.HT, it.HY, it.HFM, it.HFP, it.OUT, it.EV, it.S, it.FS, it.P, bq,
                np.zeros(N_OUT))
            if status == K.ST_DONE:
                break
            if status == ST_BAD_WOB:  # as the step path: the bit model refuses it
                bit.set_inputs(float(FX[F_OMBIT]), float(FX[F_WOB]))
            # the bit kernel stopped inside step IS[I_K] + 1: its driver flushes the events,
            # grows the history or raises (as in the step path); then resume after the bit
            bit.advance((k0 + IS[I_K] + 1) * h)
            if it.status == K.ST_UNBOUNDED:
                IS[I_FROZEN] = 1
            IS[I_PHASE] = 2
        wall = time.perf_counter() - w0
        td.set_state(tdx)
        st.omega_top = float(FX[F_OMTOP])
        st.torque_bottom = float(FX[F_TBOT])
        if self.axial is not None:
            ax.omega_bottom_in = float(FX[F_VBOT])
            bit.set_inputs(float(FX[F_OMBIT]), float(FX[F_WOB]))
        else:
            bit.set_inputs(float(FX[F_OMBIT]))
        self._tau_top = float(FX[F_TAUTOP])
        self.k = k0 + n
        self.t = self.k * h
        r = int(IS[I_ROW])
        data = {c: rec[:r, i].copy() for i, c in enumerate(RECORD)}
        return SystemResult(t=tt[:r], data=data, step=h * every, steps=n, wall_time=wall)

    def _row(self, ob=None) -> tuple:
        ob = self.bit.output_values() if ob is None else ob
        so = self.string.output_values()
        if self.axial is not None:
            fb, hl = self.axial.torque_bottom_out(), self.strings.axial_values()[1]
        else:
            fb, hl = self.bit_params.W0, math.nan
        return (self.td.omega, self.td.tau_m, so[0], so[3], ob[0], ob[1], ob[2], ob[3], ob[5],
                ob[6], ob[12], fb, hl)

    # -- state (rollback) --------------------------------------------------------------
    def get_state(self):
        ax = self.axial.get_state() if self.axial is not None else None
        return (self.td.get_state(), self.string.get_state(), self.bit.get_state(),
                self._tau_top, self.t, self.k, ax)

    def set_state(self, s) -> None:
        td, st, bit, self._tau_top, self.t, self.k, ax = s
        self.td.set_state(td)
        self.string.set_state(st)
        self.bit.set_state(bit)
        if ax is not None:
            self.axial.set_state(ax)


def drilling_metrics(res: SystemResult, a: float, settle: float = 0.5) -> dict:
    """MODEL.md section 7 over the last ``1 - settle`` of the run.

    ssi = (max - min omega_bit)/(2 mean omega_bit); stick_fraction, bounce_fraction: time
    fractions (from the bit mode); rop [m/s]; mse [Pa] = (mean(T_bit omega_bit) +
    mean(W rop))/(pi a^2 mean rop); stick_slip_period [s] (fundamental period of omega_bit
    when the bit sticks, else None); torque_range [N m] of the surface torque.
    """
    k = int(settle * (res.t.size - 1))
    w = res["omega_bit"][k:]
    rop = res["rop"][k:]
    mode = res["mode"][k:]
    mw = float(np.mean(w))
    mrop = float(np.mean(rop))
    mse = ((float(np.mean(res["torque_bit"][k:] * w)) + float(np.mean(res["wob"][k:] * rop)))
           / (math.pi * a * a * mrop) if mrop > 0 else math.inf)
    stick = float(np.mean(np.isin(mode, STUCK_MODES)))
    period = fundamental_period(w, res.step) if stick > 0 else math.nan
    tq = res["torque_top"][k:]
    return {"ssi": float((w.max() - w.min()) / (2 * mw)) if mw > 0 else math.inf,
            "stick_fraction": stick,
            "bounce_fraction": float(np.mean(np.isin(mode, OFF_BOTTOM_MODES))),
            "rop": mrop, "mse": mse, "omega_bit_mean": mw,
            "stick_slip_period": None if not math.isfinite(period) else period,
            "torque_range": float(tq.max() - tq.min())}


__all__ = ["DrillingSystem", "SystemResult", "drilling_metrics", "first_mode_hz", "RECORD",
           "fused_kernel"]
