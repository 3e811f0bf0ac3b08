"""Behaviour of the TopDrive FMU: :mod:`fmu_drill.physics.topdrive` behind FMI 2.0.

Parameters: ``controller`` (0 stiff PI, 1 SoftSpeed, 2 ZTorque) and the fields of
``TopDriveParams``, plus ``hold_initial_torque``: at the first step the integrator is
preloaded with the string torque then received, so that a steady start stays steady.
Input: ``tau_string`` [N m].
Outputs: ``omega_top`` [rad/s], ``tau_motor`` [N m], ``phi_top`` [rad]. The outputs at a
communication point come from the state; they do not depend directly on the input.
"""

from __future__ import annotations

from ..physics.topdrive import CONTROLLERS, TopDrive, TopDriveParams, pipe_impedance
from .slave import FmuSlave, Var

_D = TopDriveParams()

VARIABLES = (
    Var("controller", "parameter", "", 1, "controller: 0 stiff PI, 1 SoftSpeed, 2 ZTorque",
        type="Integer", lo=0, hi=2),
    Var("J", "parameter", "kg.m2", _D.J, "top-drive inertia", lo=1e-3, hi=1e7),
    Var("omega_sp", "parameter", "rad/s", _D.omega_sp, "speed set-point", lo=-1e3, hi=1e3),
    Var("tau_max", "parameter", "N.m", _D.tau_max, "motor torque limit", lo=1e-3, hi=1e9),
    Var("Z", "parameter", "N.m.s/rad", pipe_impedance(), "pipe torsional impedance",
        lo=1e-6, hi=1e9),
    Var("kp_stiff", "parameter", "1", _D.kp_stiff, "stiff PI: Kp = kp_stiff Z", lo=1e-6, hi=1e6),
    Var("ki_stiff", "parameter", "1/s2", _D.ki_stiff, "stiff PI: Ki = ki_stiff J", lo=0.0,
        hi=1e6),
    Var("k_soft", "parameter", "1", _D.k_soft, "SoftSpeed: Kp = k_soft Z", lo=1e-6, hi=1e3),
    Var("f_t", "parameter", "Hz", _D.f_t, "SoftSpeed tuning frequency", lo=1e-6, hi=1e3),
    Var("Jc", "parameter", "kg.m2", _D.Jc, "SoftSpeed inertia compensation (< J)", lo=0.0,
        hi=1e7),
    Var("k_zt", "parameter", "1", _D.k_zt, "ZTorque feedback gain", lo=0.0, hi=1.0),
    Var("f_hp", "parameter", "Hz", _D.f_hp, "ZTorque high-pass corner", lo=1e-6, hi=1e3),
    Var("hold_initial_torque", "parameter", "", True, "preload the integrator with the string "
        "torque of the first step (steady start)", type="Boolean"),
    Var("tau_string", "input", "N.m", 0.0, "string torque at the surface", lo=-1e9, hi=1e9),
    Var("omega_top", "output", "rad/s", description="top-drive angular velocity"),
    Var("tau_motor", "output", "N.m", description="motor torque"),
    Var("phi_top", "output", "rad", description="top-drive angle"),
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
        self.core = TopDrive(p)
        self._fresh = bool(self["hold_initial_torque"])
        self._vr_tau = self._vr["tau_string"]
        self._vr_out = (self._vr["omega_top"], self._vr["tau_motor"], self._vr["phi_top"])

    def _step(self, t_end: float) -> str | None:
        tau = float(self._vals[self._vr_tau])
        if self._fresh and self.core.t == 0.0:
            self.core.preload(tau)
        self.core.step(t_end - self.time, tau)
        return None

    def _outputs(self) -> None:
        c, vals = self.core, self._vals
        a, b, d = self._vr_out
        vals[a], vals[b], vals[d] = c.omega, c.tau_m, c.phi

    def _core_to_bytes(self) -> bytes:
        import struct

        return struct.pack("<8d", *self.core.get_state())

    def _core_from_bytes(self, b: bytes) -> None:
        import struct

        self.core.set_state(struct.unpack("<8d", b))
