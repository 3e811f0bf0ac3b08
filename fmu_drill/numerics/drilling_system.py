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

The coupling is one compiled definition, :func:`.drilling_kernel.coupling_step` (the top
drive's law :func:`fmu_drill.physics.topdrive.topdrive_step`, the string's CFL-1 step
:mod:`.string_stepper`, the bit kernel's ``advance`` on the integrator's own buffers), on
per-component records; :meth:`DrillingSystem.run` calls its loop
(:func:`.drilling_kernel.system_steps`) once for a whole run (``fused``, the default) or once
per communication step (``fused=False``, :meth:`DrillingSystem.step_once`): the same results
bit for bit (tests/test_string_system.py). When the bit kernel stops for its buffers (events
full, history full) or an error, the loop returns; :meth:`DrillBitModel.advance` finishes
that communication step's bit advance (flushing, growing, raising) and the loop resumes. The
three-FMU system (:mod:`fmu_drill.cosim.string_system`) runs the same models through FMI with
the same order; numba is never used inside an FMU.

With a mud motor (``motor=MotorParams(...)``, a preset's ``[motor]`` table;
:mod:`fmu_drill.physics.mud_motor`, docs/motor.md) the motor sits between the string's
bottom and the bit: the string's bottom speed drives its stator, its rotor speed is the bit's
top speed, the bit's string torque loads the rotor and the motor's reactive torque the
string's bottom (the order of the four-FMU master: top drive, string, motor, bit).

Metrics (MODEL.md section 7) over the settled part: :func:`drilling_metrics`; the motor's:
:func:`motor_metrics`.
"""

from __future__ import annotations

import functools
import math
import time
from dataclasses import dataclass, field

import numpy as np

from ..errors import ParameterError, check_finite, check_positive
from ..jit import ENABLED as NUMBA
from ..physics.autodriller import (
    MODES,
    AutodrillerParams,
    ad_engage,
    ad_hold,
    ad_start,
)
from ..physics.coupled import OFF_BOTTOM_MODES, STUCK_MODES, SIParams
from ..physics.mud_motor import N_MO, MotorParams
from ..physics.string import DrillString, StringPreset, as_preset
from ..physics.topdrive import CONTROLLERS, TopDrive, TopDriveParams
from ..physics.torque_drag import tension_static
from . import coupled_kernel as K
from .drillbit_model import N_OUT, DrillBitModel
from .drilling_kernel import (
    A_ROP,
    A_V,
    F_OMBIT,
    F_TAUTOP,
    F_WB,
    F_WOB,
    I_AXIAL,
    I_FROZEN,
    I_K,
    I_MOTOR,
    I_OFFB,
    I_PHASE,
    I_ROW,
    I_SAMPLE,
    I_WALL,
    N_AD,
    N_FX,
    N_IS,
    ST_BAD_WOB,
    BitRec,
    TopDriveRec,
    kernel,
)
from .metrics import fundamental_period
from .string_kernel import DrillStringModel, StringModel, modes
from .string_wall import WallContact, along_hole_weight, well_contact

RECORD = ("omega_top", "tau_motor", "torque_top", "omega_string_bottom", "omega_bit",
          "torque_string", "torque_bit", "wob", "rop", "depth", "mode", "force_bottom",
          "hook_load")
RECORD_UNITS = {"omega_top": "rad/s", "tau_motor": "N m", "torque_top": "N m",
                "omega_string_bottom": "rad/s", "omega_bit": "rad/s", "torque_string": "N m",
                "torque_bit": "N m", "wob": "N", "rop": "m/s", "depth": "m", "mode": "1",
                "force_bottom": "N", "hook_load": "N"}
# with a mud motor (physics.mud_motor) two more columns: its differential pressure and its
# own speed (the rotor's relative to the stator, the string's bottom)
MOTOR_RECORD = ("motor_dp", "omega_motor")
MOTOR_UNITS = {"motor_dp": "Pa", "omega_motor": "rad/s"}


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
                  string: DrillString | None = None, topdrive: dict | None = None,
                  motor: MotorParams | None = None):
    """(preset, string, bit SIParams, TopDriveParams) of a string preset: the set-point from
    ``rpm`` [rev/min] (default the preset's), the weight ``wob`` [N] (default the preset's),
    SoftSpeed's f_t defaulting to the string's first mode (top clamped, the bit inertia I at
    the bottom) and the controllers' Z to the top section's impedance; ``string`` replaces the
    preset's string, ``topdrive`` overrides controller settings; with a mud ``motor`` the
    bit's steady speed is the surface speed plus the motor's at the bit's steady torque
    (:meth:`MotorParams.speed`). The one definition used by the in-process system and the
    three- and four-FMU systems."""
    p = as_preset(preset)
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
    if motor is not None:
        bitp = SIParams(**{**bit, "Omega0": omega + motor.speed(bitp.T0)})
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


@functools.lru_cache(maxsize=32)
def first_mode_hz(string: DrillString, end_inertia: float = 0.0, cells: int = 400) -> float:
    """First natural frequency [Hz] of the discretised string, top clamped (the drive holds
    the speed), ``end_inertia`` [kg m^2] at the bottom (computed once per string: the
    systems, the controller tuning and the summaries of one preset ask for it again)."""
    m = StringModel(string.with_(end_inertia=end_inertia, sections=tuple(
        s.__class__(s.length, s.od, s.id, s.material, 0.0, s.name) for s in string.sections)),
        cells=cells)
    return float(modes(m, 1)[0])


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
                 perturbation: float = 0.0, axial: bool = True, hook: str = "load",
                 wall: WallContact | None = None, off_bottom: bool = False,
                 start: str = "steady", string_weight: float | None = None,
                 autodriller: AutodrillerParams | None = None,
                 motor: MotorParams | None = None):
        self.h = check_positive("step", step, "s")
        if not isinstance(bit, SIParams):
            raise ParameterError("bit", type(bit).__name__, "an SIParams")
        if start not in ("steady", "rest"):
            raise ParameterError("start", start, "'steady' (drilling, or off bottom rotating "
                                 "at the set-point) or 'rest'")
        if wall is not None and not isinstance(wall, WallContact):
            raise ParameterError("wall", type(wall).__name__, "a WallContact or None")
        self.off_bottom = bool(off_bottom)
        if motor is not None and not isinstance(motor, MotorParams):
            raise ParameterError("motor", type(motor).__name__, "a MotorParams or None")
        if motor is not None and (self.off_bottom or start != "steady"):
            raise ParameterError("motor", "off bottom" if self.off_bottom else start,
                                 "a motor on bottom from steady drilling")
        self.motor = motor
        if self.off_bottom:  # the bit leaves the rock: the lumped BHA is the string's end
            string = string.with_(end_inertia=string.end_inertia + bit.I)
            axial = False  # the string hangs from the hook at rest axially
        self.wall = wall
        if autodriller is not None:
            if not isinstance(autodriller, AutodrillerParams):
                raise ParameterError("autodriller", type(autodriller).__name__,
                                     "an AutodrillerParams or None")
            if self.off_bottom or not axial:
                raise ParameterError("autodriller", autodriller.mode, "on bottom with the "
                                     "axial string (not with off_bottom or axial=False)")
            hook = "velocity"  # the autodriller moves the block
        self.autodriller = autodriller
        self.strings = DrillStringModel(string, dt=string_dt or self.h, hook=hook,
                                        friction=wall is not None)
        if wall is not None:
            wall.apply(self.strings)
        self.string = self.strings.torsion
        # the axial string (None: the bit keeps the constant weight W0, as before issue 9)
        self.axial = self.strings.axial if axial else None
        self.bit = DrillBitModel(bit, friction=friction, h=h_bit, perturbation=perturbation)
        omega0 = 0.0 if start == "rest" else bit.Omega0
        if motor is not None:  # the string turns at the surface speed, the bit faster
            omega0 = topdrive.omega_sp
        self.td = TopDrive(topdrive, omega0=omega0)
        self.bit_params = bit
        self.td_params = topdrive
        # steady drilling: bit torque T0, string twisted to carry it, drive preloaded; axially
        # the string moves at the rate of penetration V0 and carries W0 to the bit; off
        # bottom: no bit torque, no motion axially; at rest: nothing moves
        ob = self.bit.output_values()
        t0 = 0.0 if self.off_bottom else ob[1]
        v0 = 0.0 if self.off_bottom or start == "rest" else bit.V0
        self.strings.set_steady(omega0, t0, v0, 0.0 if self.off_bottom else bit.W0)
        # the bit's axial velocity now (V0, or off it with a perturbed start), as the FMUs'
        # master passes it before the first step
        self.strings.axial.set_inputs(omega_bottom=ob[5])
        # the coupling state (drilling_kernel): the string's top torque for the first step
        self._IS = np.zeros(N_IS, dtype=np.int64)
        self._IS[I_AXIAL] = 1 if axial else 0
        self._IS[I_WALL] = 1 if wall is not None else 0
        self._IS[I_OFFB] = 1 if self.off_bottom else 0
        self._IS[I_MOTOR] = 1 if motor is not None else 0
        # the motor: the rotor at the bit's speed, dp carrying the bit's steady torque
        self._mo = (np.zeros(N_MO) if motor is None else
                    motor.record(self.h, bit.Omega0, t0 / motor.a, t0, omega0))
        self.columns = RECORD + (MOTOR_RECORD if motor is not None else ())
        self._FX = np.zeros(N_FX)
        self._FX[[F_TAUTOP, F_OMBIT, F_WOB, F_WB]] = (
            self.string.output_values()[0], bit.Omega0, self.bit._wob,
            string.buoyed_weight() if string_weight is None else string_weight)
        self.td.preload(self._FX[F_TAUTOP])
        self._ad = np.zeros(N_AD)
        if autodriller is not None:
            # steady drilling: the block lowered at V0, the integrator holding it (bumpless)
            ad_start(self._ad, autodriller, v0, bit.W0, ob[5])
            self.strings.axial.set_inputs(omega_top=v0)
        td = self.td
        self._tdq = np.array([topdrive.omega_sp, topdrive.J, td.jc, td.kp, td.ki,
                              topdrive.tau_max, topdrive.Z, topdrive.k_zt, topdrive.f_hp])
        self._row = np.zeros(N_OUT)  # the bit's output row in the records
        self._rec1 = np.zeros((len(self.columns), 1))
        self.t = 0.0
        self.k = 0  # communication steps taken (time = k h, no accumulated round-off)

    @classmethod
    def from_preset(cls, preset: str | StringPreset, controller: str = "softspeed",
                    rpm: float | None = None, wob: float | None = None, step: float = 1e-3,
                    **kw) -> DrillingSystem:
        """The system of a string preset (models/presets/strings; a name is loaded once);
        SoftSpeed's f_t defaults to the string's first mode (top clamped, the bit inertia I at
        the bottom) and Z of the controllers to the top section's impedance. ``motor``: the
        preset's ``[motor]`` by default, None for none, or a :class:`MotorParams`."""
        p = as_preset(preset)
        if kw.get("motor", True) is True:  # the preset's motor (None: none)
            kw["motor"] = p.motor
        p, string, bitp, tdp = preset_system(p, controller, rpm, wob, motor=kw["motor"])
        kw.setdefault("h_bit", min(step, bitp.t_star))  # one bit step per communication step
        if "wall" not in kw:
            kw["wall"] = well_contact(p, 0.0 if kw.get("off_bottom") else bitp.W0)
        if "string_weight" not in kw and kw.get("off_bottom"):  # the hook holds it all
            kw["string_weight"] = float(tension_static(p, 0.0))
        elif "string_weight" not in kw and np.any(p.well.trajectory.stations[:, 1] != 0.0):
            kw["string_weight"] = along_hole_weight(p)
        return cls(string, bitp, tdp, step=step, **kw)

    @property
    def block_velocity(self) -> float | None:
        """The block speed now [m/s] (down > 0): the autodriller's, or the one held by
        :meth:`hold_block_velocity`; None without an autodriller."""
        return float(self._ad[A_V]) if self.autodriller is not None else None

    def hold_block_velocity(self, v: float) -> None:
        """Release the autodriller and move the block at ``v`` [m/s] (down > 0, < 0 picks the
        string up; |v| <= 1 m/s) from the next step on, the driller's hand on the brake:
        lowering to tag bottom, picking up off bottom (the bit lifts off when the string
        pulls it). :meth:`engage_autodriller` gives the block back to the autodriller."""
        if self.autodriller is None:
            raise ParameterError("block velocity", v, "a system with an autodriller (it moves "
                                 "the block: hook velocity held)")
        v = check_finite("block velocity", v)
        if abs(v) > 1.0:
            raise ParameterError("block velocity", v, "in [-1, 1] m/s (down > 0)")
        ad_hold(self._ad, v)
        self.strings.axial.set_inputs(omega_top=v)

    def engage_autodriller(self, mode: str, setpoint: float, wob_max: float | None = None
                           ) -> None:
        """The autodriller holds ``setpoint`` (mode "wob" [N] or "rop" [m/s]; ``wob_max`` [N]
        the weight limit of the ROP mode) from the next step, bumplessly
        (:func:`~fmu_drill.physics.autodriller.ad_engage`: its filters restart at the last
        step's measurements after the block was held by hand)."""
        if self.autodriller is None:
            raise ParameterError("autodriller", mode, "a system built with an autodriller")
        if mode not in MODES:
            raise ParameterError("autodriller mode", mode, " or ".join(MODES))
        if mode == "rop" and wob_max is None:
            wob_max = 1e6  # (AutodrillerParams' default: no limit)
        ad_engage(self._ad, mode, check_finite("autodriller set-point", setpoint), wob_max,
                  float(self._FX[F_WOB]) if self.axial is not None else 0.0,
                  float(self._ad[A_ROP]))

    @property
    def _tau_top(self) -> float:
        """The string's top torque the top drive sees in the next step [N m]."""
        return float(self._FX[F_TAUTOP])

    # -- stepping: the one coupling (drilling_kernel) -------------------------------------
    @property
    def fusable(self) -> bool:
        """Whether :meth:`run`'s loop is compiled (numba on); it runs as plain Python
        otherwise, the same code."""
        return NUMBA

    def _records(self):
        td, it = self.td, self.bit.integrator
        return (TopDriveRec(np.array(td.get_state(), dtype=float), self._tdq, td.ctrl),
                (self.string.F, self.string.I), (self.strings.axial.F, self.strings.axial.I),
                BitRec(*it.buffers, self.bit.sc, self._row))

    def _advance(self, n: int, every: int, rec: np.ndarray, tt: np.ndarray, row: int,
                 sample: bool = False) -> None:
        """``n`` communication steps through the loop of :mod:`.drilling_kernel`, a sample
        into rec, tt every ``every``-th from sample ``row`` on (first one of the state now
        when ``sample``); the bit's Python driver finishes a step whose bit advance stopped,
        then the loop resumes."""
        bit = self.bit
        it = bit.integrator
        IS, FX = self._IS, self._FX
        IS[[I_K, I_PHASE, I_ROW, I_SAMPLE]] = (0, 0, row, 1 if sample else 0)
        IS[I_FROZEN] = 1 if it.status == K.ST_UNBOUNDED else 0
        steps = kernel()
        td, tor, ax, _ = self._records()
        k0 = self.k
        while True:
            bitr = self._records()[3]  # the driver may have replaced its buffers
            status = steps(n, k0, self.h, every, td, tor, ax, bitr, IS, FX, rec, tt, self._ad,
                           self._mo)
            if status == K.ST_DONE:
                break
            if status == ST_BAD_WOB:  # as the bit model refuses it (ParameterError)
                bit.set_inputs(float(FX[F_OMBIT]), float(FX[F_WOB]))
            # the bit kernel stopped inside step IS[I_K] + 1: its driver flushes the events,
            # grows the history or raises; then resume after the bit
            bit.advance((k0 + IS[I_K] + 1) * self.h)
            if it.status == K.ST_UNBOUNDED:
                IS[I_FROZEN] = 1
            IS[I_PHASE] = 2
        if n == 0:  # a sample only
            return
        self.td.set_state(td.X)
        if self.axial is not None:
            bit.set_inputs(float(FX[F_OMBIT]), float(FX[F_WOB]))
        else:
            bit.set_inputs(float(FX[F_OMBIT]))
        self.k = k0 + n
        self.t = self.k * self.h

    def step_once(self) -> None:
        """One communication step (Gauss-Seidel: top drive, string, bit)."""
        self._advance(1, 2, self._rec1, self._rec1[0], 0)  # (2: no sample taken)

    def run(self, t_end: float, record_every: int = 1, fused: bool | None = None
            ) -> SystemResult:
        """Advance to ``t_end`` [s] (a multiple of the step from now), recording every
        ``record_every`` steps (row 0: the state now).

        fused: True (the default) runs the whole span in one call of the compiled loop; False
        one call per communication step (:meth:`step_once`, the record taken between the
        calls). Both give the same results bit for bit.
        """
        n = int(round((t_end - self.t) / self.h))
        if n < 1 or abs(self.t + n * self.h - t_end) > 1e-9 * max(1.0, abs(t_end)):
            raise ParameterError("t_end", t_end, f"the current time plus a positive multiple "
                                 f"of the step {self.h:g} s")
        every = max(1, int(record_every))
        rows = n // every + 1
        rec = np.zeros((len(self.columns), rows))  # a row per column: no copies at the end
        tt = np.zeros(rows)
        w0 = time.perf_counter()
        if fused is None or fused:
            self._advance(n, every, rec, tt, 0, sample=True)
        else:
            self._record(rec, tt, 0)
            for k in range(1, n + 1):
                self.step_once()
                if k % every == 0:
                    self._record(rec, tt, k // every)
        wall = time.perf_counter() - w0
        data = dict(zip(self.columns, rec, strict=True))
        units = dict(RECORD_UNITS) | (MOTOR_UNITS if self.motor is not None else {})
        return SystemResult(t=tt, data=data, step=self.h * every, steps=n, wall_time=wall,
                            units=units)

    def _record(self, rec: np.ndarray, tt: np.ndarray, r: int) -> None:
        """Sample r of rec (a row per column) and tt from the state now (the loop for no
        step)."""
        self._advance(0, 1, rec, tt, r, sample=True)

    # -- state (rollback) --------------------------------------------------------------
    def get_state(self):
        ax = self.axial.get_state() if self.axial is not None else None
        return (self.td.get_state(), self.string.get_state(), self.bit.get_state(),
                self._tau_top, self.t, self.k, ax, self._ad.copy(), float(self._FX[F_WOB]),
                self._mo.copy())

    def set_state(self, s) -> None:
        td, st, bit, tau_top, self.t, self.k, ax, ad, wob, mo = s
        self._mo[:] = mo
        self._ad[:] = ad
        self._FX[F_WOB] = wob
        self._FX[F_TAUTOP] = tau_top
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
    when the bit sticks, else None); torque_range [N m], surface_torque_mean and
    surface_torque_max [N m] of the surface torque; hook_load_mean [N] (None without the
    axial string).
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
    hook = res["hook_load"][k:]
    return {"surface_torque_mean": float(np.mean(tq)), "surface_torque_max": float(tq.max()),
            "hook_load_mean": float(np.mean(hook)) if np.all(np.isfinite(hook)) else None,
            "ssi": float((w.max() - w.min()) / (2 * mw)) if mw > 0 else math.inf,
            "stick_fraction": stick,
            "bounce_fraction": float(np.mean(np.isin(mode, OFF_BOTTOM_MODES))),
            "rop": mrop, "mse": mse, "omega_bit_mean": mw,
            "stick_slip_period": None if not math.isfinite(period) else period,
            "torque_range": float(tq.max() - tq.min())}


def motor_metrics(motor: MotorParams | None, res: SystemResult, settle: float = 0.5) -> dict:
    """The motor's figures over the last ``1 - settle`` of a run: ssi_string_bottom (the SSI
    of the string's bottom speed, the stator's), motor_dp_mean, motor_dp_max [Pa],
    omega_motor_mean [rad/s], flow_rate [m3/s], stall_torque [N m]; {"motor": None} without
    a motor."""
    if motor is None:
        return {"motor": None}
    k = int(settle * (res.t.size - 1))
    w = res["omega_string_bottom"][k:]
    dp = res["motor_dp"][k:]
    mw = float(np.mean(w))
    return {"motor": "on", "flow_rate": motor.flow_rate, "stall_torque": motor.stall_torque,
            "ssi_string_bottom": float(np.ptp(w) / (2 * mw)) if mw > 0 else math.inf,
            "motor_dp_mean": float(np.mean(dp)), "motor_dp_max": float(np.max(dp)),
            "omega_motor_mean": float(np.mean(res["omega_motor"][k:]))}


__all__ = ["DrillingSystem", "motor_metrics", "SystemResult", "drilling_metrics",
           "first_mode_hz", "RECORD", "MOTOR_RECORD",
           "preset_system", "run_window"]
