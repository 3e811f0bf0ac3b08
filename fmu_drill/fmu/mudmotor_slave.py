"""Behaviour of the MudMotor FMU: :mod:`fmu_drill.physics.mud_motor` behind FMI 2.0.

Variables (SI; value references follow this order):

* parameters (rows of ``fmu_drill.ranges.MOTOR``): ``displacement`` [m3/rev],
  ``torque_max`` [N m] at ``dp_max`` [Pa] (the torque limit; torque_max <= displacement dp_max
  / (2 pi)), ``leakage`` [m3/(s Pa)], ``rotor_inertia`` [kg m2], ``motor_volume`` [m3],
  ``bulk_modulus`` [Pa]; ``omega_rotor_init`` [rad/s], ``dp_init`` [Pa]: the initial state
  (steady running at the bit's torque T0: dp_init = T0 / a, omega_rotor_init = the string's
  speed plus the motor's, ``cosim.string_system.motor_starts``).
* inputs: ``flow_rate`` [m3/s] (>= 0), ``omega_stator`` [rad/s] (the string's bottom speed),
  ``torque_load`` [N m] (the torque the bit's spring takes from the rotor, DrillBit's
  torque_string); a value out of its range (a flow below 0) makes the next doStep return
  fmi2Discard with the input named in the log.
* outputs: ``omega_rotor`` [rad/s] (the rotor's speed: to DrillBit.omega_top; a state),
  ``torque_stator`` [N m] (the motor's torque a min(dp, dp_max), on the stator in reaction:
  to DrillString.torque_bottom; a function of the state dp), ``dp`` [Pa] (state),
  ``omega_motor`` [rad/s] (the rotor relative to the stator speed of the last step, so no
  direct feedthrough either). No output depends directly on an input, so the four-FMU loop
  has no algebraic loop.

The step is :func:`~fmu_drill.physics.mud_motor.motor_step` (exact over the communication
step, the propagators computed again when the step size changes); numba is never used. The
FMU state is the motor's record (28 doubles) with the held values.
"""

from __future__ import annotations

import numpy as np

from ..physics.mud_motor import (
    M_H,
    M_P,
    M_Q,
    M_W,
    M_WS,
    N_MO,
    MotorParams,
    motor_step,
    motor_torque,
)
from ..ranges import MOTOR
from .slave import FmuSlave, Var, ranged

_PARAMS = ("displacement", "torque_max", "dp_max", "leakage", "rotor_inertia", "motor_volume",
           "bulk_modulus")

VARIABLES = (
    *(ranged(MOTOR[k], "parameter") for k in _PARAMS),
    ranged(MOTOR["omega_rotor_init"], "parameter"),
    ranged(MOTOR["dp_init"], "parameter"),
    ranged(MOTOR["flow_rate"], "input"),
    ranged(MOTOR["omega_stator"], "input"),
    ranged(MOTOR["torque_load"], "input"),
    Var("omega_rotor", "output", "rad/s", description="rotor speed (to the bit; a state)"),
    Var("torque_stator", "output", "N.m", description="motor torque a min(dp, dp_max), on the "
        "stator in reaction (to the string's bottom; a function of the state dp)"),
    Var("dp", "output", "Pa", description="differential pressure across the power section "
        "(a state)"),
    Var("omega_motor", "output", "rad/s", description="motor speed: the rotor relative to the "
        "stator (its speed held over the last step)"),
)


class MudMotorSlave(FmuSlave):
    """pythonfmu slave of the MudMotor FMU (the class in models/ only names it)."""

    VARIABLES = VARIABLES
    description = "Positive-displacement mud motor (physics.mud_motor), fmu-drill"

    def _create(self) -> None:
        self.params = MotorParams(**{k: float(self[k]) for k in _PARAMS},
                                  flow_rate=float(self["flow_rate"]))
        self._use(self.params.record(1e-3, float(self["omega_rotor_init"]),
                                     float(self["dp_init"]), float(self["torque_load"]),
                                     float(self["omega_stator"])))
        vr = self._vr
        self._vr_in = (vr["flow_rate"], vr["omega_stator"], vr["torque_load"])
        self._vr_out = (vr["omega_rotor"], vr["torque_stator"], vr["dp"], vr["omega_motor"])

    def _use(self, record: np.ndarray) -> None:
        """The record as the core; the step works on a memoryview of it (its elements are
        Python floats: 1.3 us a step against 3.5 with numpy scalars), the same function."""
        self.core = record
        self._m = memoryview(record)

    def _step(self, t_end: float) -> str | None:
        mo = self._m
        h = t_end - self.time
        # a new step size: its propagators, the state kept (1e-9: the round-off of t_end -
        # time at a large t is not a new step)
        if abs(h - mo[M_H]) > 1e-9 * h:
            new = self.params.record(h, mo[M_W], mo[M_P], 0.0)
            new[M_W:] = self.core[M_W:]
            self._use(new)
            mo = self._m
        mv = self._mv
        q, ws, tl = self._vr_in
        mo[M_Q] = mv[q]
        motor_step(mo, mv[ws], mv[tl])
        return None

    def _outputs(self) -> None:
        mo, vals = self._m, self._mv
        a, b, c, d = self._vr_out
        vals[a] = mo[M_W]
        vals[b] = motor_torque(mo)
        vals[c] = mo[M_P]
        vals[d] = mo[M_W] - mo[M_WS]  # (the stator speed of the last step)

    def _core_get_state(self):
        return self.core.copy()

    def _core_set_state(self, s) -> None:
        self._use(np.array(s, dtype=float))

    def _core_to_bytes(self) -> bytes:
        return self.core.astype("<f8").tobytes()

    def _core_from_bytes(self, b: bytes) -> None:
        if len(b) != 8 * N_MO:
            raise ValueError(f"a MudMotor state holds {8 * N_MO} bytes, not {len(b)}")
        self._use(np.frombuffer(b, dtype="<f8").astype(float))


__all__ = ["MudMotorSlave", "VARIABLES"]
