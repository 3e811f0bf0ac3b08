"""Behaviour of the TopDrive FMU: :mod:`fmu_drill.physics.topdrive` behind FMI 2.0.

Parameters: ``controller`` (0 stiff PI, 1 SoftSpeed, 2 ZTorque) and the fields of
``TopDriveParams``, plus ``hold_initial_torque``: at the first step the integrator is
preloaded with the string torque then received, so that a steady start stays steady;
``start_at_rest``: the drive starts at rest (omega 0) instead of at the set-point (a start-up).
Input: ``tau_string`` [N m].
Outputs: ``omega_top`` [rad/s], ``tau_motor`` [N m], ``phi_top`` [rad]. The outputs at a
communication point come from the state; they do not depend directly on the input.

The axial channel (issue 16 item 4): the block speed ``block_velocity`` [m/s] (down > 0), for
the DrillString's ``velocity_hook`` (its hook 1): by hand (``autodriller`` 0, the tunable
``block_speed``) or by the autodriller of :mod:`fmu_drill.physics.autodriller` (1: holding the
weight ``ad_wob_setpoint`` [N], 2: the rate of penetration ``ad_rop_setpoint`` [m/s], weight
limit ``ad_wob_max``) on the inputs ``wob_measured`` [N] (the string's force on the bit) and
``rop_measured`` [m/s] (the bit's), the same law and record as the in-process coupling
(``ad_step``, ``ad_start``, ``ad_engage``, ``ad_hold``). ``omega_sp`` and these set-points are
tunable: a master changes them between steps (a driller's procedure); a change of mode, or
engaging after the block was held by hand, is bumpless. With the defaults (by hand, speed 0)
the channel does nothing.
"""

from __future__ import annotations

import struct
from dataclasses import replace

import numpy as np

from ..physics.autodriller import (
    A_GW,
    A_ON,
    A_TF,
    A_V,
    A_VMAX,
    A_VMIN,
    DEFAULT_GAINS,
    MODES,
    N_AD,
    AutodrillerParams,
    ad_engage,
    ad_hold,
    ad_start,
    ad_step,
)
from ..physics.topdrive import CONTROLLERS, TopDrive, TopDriveParams, pipe_impedance
from ..ranges import TOPDRIVE
from .slave import FmuSlave, Var, ranged

_D = TopDriveParams()

_AD = AutodrillerParams()
_GAINS = {"ad_kp_wob": DEFAULT_GAINS["wob"][0], "ad_ki_wob": DEFAULT_GAINS["wob"][1],
          "ad_kp_rop": DEFAULT_GAINS["rop"][0], "ad_ki_rop": DEFAULT_GAINS["rop"][1]}
TUNABLE = ("autodriller", "block_speed", "ad_wob_setpoint", "ad_rop_setpoint", "ad_wob_max")
_AD_FIXED = ("ad_kp_wob", "ad_ki_wob", "ad_kp_rop", "ad_ki_rop", "ad_v_min", "ad_v_max",
             "ad_wob_gain", "ad_filter_time", "ad_wob_init", "ad_rop_init")

VARIABLES = (
    ranged(TOPDRIVE["controller"], "parameter"),
    ranged(TOPDRIVE["J"], "parameter", _D.J),
    ranged(TOPDRIVE["omega_sp"], "parameter", _D.omega_sp, tunable=True),
    ranged(TOPDRIVE["tau_max"], "parameter", _D.tau_max),
    ranged(TOPDRIVE["Z"], "parameter", pipe_impedance()),
    *(ranged(TOPDRIVE[k], "parameter", getattr(_D, k))
      for k in ("kp_stiff", "ki_stiff", "k_soft", "f_t", "Jc", "k_zt", "f_hp")),
    Var("hold_initial_torque", "parameter", "", True, "preload the integrator with the string "
        "torque of the first step (steady start)", type="Boolean"),
    Var("start_at_rest", "parameter", "", False, "start at rest (omega_top 0: a start-up) "
        "instead of turning at omega_sp", type="Boolean"),
    *(ranged(TOPDRIVE[k], "parameter", tunable=True) for k in TUNABLE),
    *(ranged(TOPDRIVE[k], "parameter", _GAINS.get(k)) for k in _AD_FIXED),
    ranged(TOPDRIVE["tau_string"], "input"),
    ranged(TOPDRIVE["wob_measured"], "input"),
    ranged(TOPDRIVE["rop_measured"], "input"),
    Var("omega_top", "output", "rad/s", description="top-drive angular velocity"),
    Var("tau_motor", "output", "N.m", description="motor torque"),
    Var("phi_top", "output", "rad", description="top-drive angle"),
    Var("block_velocity", "output", "m/s", description="block (hook) speed, down > 0: by hand "
        "or the autodriller's"),
)

_FIELDS = ("J", "omega_sp", "tau_max", "Z", "kp_stiff", "ki_stiff", "k_soft", "f_t", "Jc",
           "k_zt", "f_hp")


class TopDriveSlave(FmuSlave):
    """pythonfmu slave of the TopDrive FMU (the class in models/ only names it)."""

    VARIABLES = VARIABLES
    description = "Top drive with motor torque limit and stiff PI / SoftSpeed / ZTorque, fmu-drill"

    def _create(self) -> None:
        p = TopDriveParams(controller=CONTROLLERS[int(self["controller"])],
                           **{k: float(self[k]) for k in _FIELDS})
        self.core = TopDrive(p, omega0=0.0 if self["start_at_rest"] else None)
        self._fresh = bool(self["hold_initial_torque"])
        vr = self._vr
        self._vr_tau = vr["tau_string"]
        self._vr_out = (vr["omega_top"], vr["tau_motor"], vr["phi_top"], vr["block_velocity"])
        self._vr_sp = vr["omega_sp"]
        self._vr_ad = tuple(vr[k] for k in TUNABLE)
        self._vr_meas = (vr["wob_measured"], vr["rop_measured"])
        self._gains = {"wob": (float(self["ad_kp_wob"]), float(self["ad_ki_wob"])),
                       "rop": (float(self["ad_kp_rop"]), float(self["ad_ki_rop"]))}
        # the axial channel: the record AD and the set-points it was last given
        self._ad = np.zeros(N_AD)
        self._applied = self._axial_inputs()
        mode = int(self["autodriller"])
        if mode == 0:
            ad_hold(self._ad, float(self["block_speed"]))
        else:
            name = MODES[mode - 1]
            ad_start(self._ad, AutodrillerParams(
                name, self._setpoint(mode), *self._gains[name], v_max=float(self["ad_v_max"]),
                v_min=float(self["ad_v_min"]), wob_max=float(self["ad_wob_max"]),
                wob_gain=float(self["ad_wob_gain"]),
                filter_time=float(self["ad_filter_time"])), float(self["block_speed"]),
                float(self["ad_wob_init"]), float(self["ad_rop_init"]))
        self._ad[[A_VMIN, A_VMAX, A_GW, A_TF]] = (
            float(self["ad_v_min"]), float(self["ad_v_max"]), float(self["ad_wob_gain"]),
            float(self["ad_filter_time"]))

    def _axial_inputs(self) -> tuple:
        mv = self._mv
        return tuple(mv[v] for v in self._vr_ad)

    def _setpoint(self, mode: int) -> float:
        return float(self["ad_wob_setpoint"] if mode == 1 else self["ad_rop_setpoint"])

    def _axial(self, h: float) -> None:
        """The block speed of this step: the set-points given since the last step applied
        (bumpless), then by hand or the autodriller's law on the measurements."""
        now = self._axial_inputs()
        ad = self._ad
        if now != self._applied:
            mode, speed = int(now[0]), now[1]
            if mode == 0:
                ad_hold(ad, speed)
            else:
                mv = self._mv
                ad_engage(ad, MODES[mode - 1], self._setpoint(mode), now[4], mv[self._vr_meas[0]],
                          mv[self._vr_meas[1]], self._gains[MODES[mode - 1]])
            self._applied = now
        if ad[A_ON] != 0.0:
            mv = self._mv
            ad_step(ad, h, mv[self._vr_meas[0]], mv[self._vr_meas[1]])

    def _step(self, t_end: float) -> str | None:
        mv = self._mv
        tau = mv[self._vr_tau]
        sp = mv[self._vr_sp]
        if sp != self.core.p.omega_sp:  # a new set-point (tunable)
            self.core.p = replace(self.core.p, omega_sp=sp)
        if self._fresh and self.core.t == 0.0:
            self.core.preload(tau)
        h = t_end - self.time
        self.core.step(h, tau)
        self._axial(h)
        return None

    def _outputs(self) -> None:
        c, vals = self.core, self._mv
        a, b, d, e = self._vr_out
        vals[a], vals[b], vals[d], vals[e] = c.omega, c.tau_m, c.phi, self._ad[A_V]

    def _core_get_state(self):
        return (self.core.get_state(), self.core.p.omega_sp, self._ad.copy(), self._applied)

    def _core_set_state(self, s) -> None:
        st, sp, ad, applied = s
        self.core.set_state(st)
        self.core.p = replace(self.core.p, omega_sp=sp)
        self._ad[:] = ad
        self._applied = tuple(applied)

    def _core_to_bytes(self) -> bytes:
        st, sp, ad, applied = self._core_get_state()
        return struct.pack(f"<8dd{N_AD}d{len(TUNABLE)}d", *st, sp, *ad, *applied)

    def _core_from_bytes(self, b: bytes) -> None:
        v = struct.unpack(f"<8dd{N_AD}d{len(TUNABLE)}d", b)
        self._core_set_state((v[:8], v[8], np.array(v[9:9 + N_AD]), v[9 + N_AD:]))
