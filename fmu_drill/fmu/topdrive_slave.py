"""Behaviour of the TopDrive FMU: :mod:`fmu_drill.physics.topdrive` behind FMI 2.0.

Parameters: ``controller`` (0 stiff PI, 1 SoftSpeed, 2 ZTorque) and the fields of
``TopDriveParams``, plus ``hold_initial_torque``: at the first step the integrator is
preloaded with the string torque then received, so that a steady start stays steady;
``start_at_rest``: the drive starts at rest (omega 0) instead of at the set-point (a start-up).
Input: ``tau_string`` [N m].
Outputs: ``omega_top`` [rad/s], ``tau_motor`` [N m], ``phi_top`` [rad]. The outputs at a
communication point come from the state; they do not depend directly on the input.
"""

from __future__ import annotations

from ..physics.topdrive import CONTROLLERS, TopDrive, TopDriveParams, pipe_impedance
from ..ranges import TOPDRIVE
from .slave import FmuSlave, Var, ranged

_D = TopDriveParams()

VARIABLES = (
    ranged(TOPDRIVE["controller"], "parameter"),
    *(ranged(TOPDRIVE[k], "parameter", getattr(_D, k)) for k in ("J", "omega_sp", "tau_max")),
    ranged(TOPDRIVE["Z"], "parameter", pipe_impedance()),
    *(ranged(TOPDRIVE[k], "parameter", getattr(_D, k))
      for k in ("kp_stiff", "ki_stiff", "k_soft", "f_t", "Jc", "k_zt", "f_hp")),
    Var("hold_initial_torque", "parameter", "", True, "preload the integrator with the string "
        "torque of the first step (steady start)", type="Boolean"),
    Var("start_at_rest", "parameter", "", False, "start at rest (omega_top 0: a start-up) "
        "instead of turning at omega_sp", type="Boolean"),
    ranged(TOPDRIVE["tau_string"], "input"),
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
        self.core = TopDrive(p, omega0=0.0 if self["start_at_rest"] else None)
        self._fresh = bool(self["hold_initial_torque"])
        self._vr_tau = self._vr["tau_string"]
        self._vr_out = (self._vr["omega_top"], self._vr["tau_motor"], self._vr["phi_top"])

    def _step(self, t_end: float) -> str | None:
        tau = self._mv[self._vr_tau]
        if self._fresh and self.core.t == 0.0:
            self.core.preload(tau)
        self.core.step(t_end - self.time, tau)
        return None

    def _outputs(self) -> None:
        c, vals = self.core, self._mv
        a, b, d = self._vr_out
        vals[a], vals[b], vals[d] = c.omega, c.tau_m, c.phi

    def _core_to_bytes(self) -> bytes:
        import struct

        return struct.pack("<8d", *self.core.get_state())

    def _core_from_bytes(self, b: bytes) -> None:
        import struct

        self.core.set_state(struct.unpack("<8d", b))
