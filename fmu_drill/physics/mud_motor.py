"""The positive-displacement mud motor: its equations, once (docs/motor.md).

The stator is fixed to the string's bottom (speed ``omega_s`` [rad/s]); the rotor drives the
bit (absolute speed ``omega_r`` [rad/s], the motor's own speed ``omega_m = omega_r - omega_s``).
Mud flows through it at ``Q`` [m3/s]; the differential pressure ``dp`` [Pa] across the power
section is a state through the compressibility of the mud in the motor's volume:

    Ch dp'      = Q - b (omega_r - omega_s) - c_l dp      Ch = V_c / K_mud    [m3/Pa]
    J_r omega_r' = T(dp) - T_load                          b = V / (2 pi)      [m3/rad]
    T(dp)       = a min(dp, dp_max)                        a = eta V / (2 pi)  [N m/Pa]

V [m3/rev] the displacement per revolution, c_l [m3/(s Pa)] the leakage (flow past the seal
lines, growing with dp), J_r [kg m2] the rotor's inertia (with the drive shaft), T_load
[N m] the torque the bit's spring takes from the rotor, dp_max [Pa] the motor's maximum
differential pressure and torque_max = a dp_max [N m] its torque there (the catalogue pair:
they give the efficiency eta = 2 pi torque_max / (V dp_max), in (0, 1]). The reactive torque
on the stator, hence on the string's bottom, is T(dp).

Steady (omega_r' = dp' = 0): the speed-torque line

    omega_m(T) = 2 pi (Q - c_l T / a) / V,  free speed 2 pi Q / V at T = 0,

down to the stall torque ``min(torque_max, a Q / c_l)``: above a Q / c_l the leakage takes
all the flow (omega_m = 0); above torque_max the motor's torque cannot follow and the rotor
slows until the bit stops while the string keeps turning; the pressure then rises towards
(Q + b omega_s) / c_l (the stall's pressure spike).

Numerics: over a communication step h the inputs (Q, omega_s, T_load) are held, and the
system is linear in (omega_r, dp) on each side of dp_max: the step is its exact solution
``x1 = Phi x0 + Gam f`` with the propagators computed once per h (:func:`propagators`: the
matrix exponential of the balanced augmented matrix), so the stiff hydraulic mode (here
~600 rad/s) never limits the step. The side (below or at the torque limit) is the one at the
step's start: the limit is taken up to one step late. :func:`motor_step` is a njit function
of one float64 record (:data:`N_MO` entries): the in-process coupling
(:mod:`fmu_drill.numerics.drilling_kernel`, numba on) and the MudMotor FMU (numba off) run
this one definition.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields, replace

import numpy as np

from ..errors import ParameterError
from ..jit import njit
from ..ranges import MOTOR, fmt

# the record MO: propagators (below the limit: PU, at it: PS; each Phi 2x2 then Gam 2x2,
# row-major), constants, state, held inputs
M_PU, M_PS = 0, 8
M_A, M_B, M_PMAX, M_J, M_CH, M_CL, M_H = range(16, 23)
# state omega_r [rad/s], dp [Pa]; held T_load [N m], Q [m3/s], omega_s [rad/s]
M_W, M_P, M_TL, M_Q, M_WS = range(23, 28)
N_MO = 28

PARAMS = ("displacement", "torque_max", "dp_max", "leakage", "rotor_inertia", "motor_volume",
          "bulk_modulus", "flow_rate")


@dataclass(frozen=True)
class MotorParams:
    """A mud motor (SI; rows of :data:`fmu_drill.ranges.MOTOR`): displacement [m3/rev],
    torque_max [N m] at dp_max [Pa], leakage [m3/(s Pa)], rotor_inertia [kg m2],
    motor_volume [m3] of mud in the power section, bulk_modulus [Pa] of the mud, flow_rate
    [m3/s] (constant in process; an input of the FMU)."""

    displacement: float = MOTOR["displacement"].default
    torque_max: float = MOTOR["torque_max"].default
    dp_max: float = MOTOR["dp_max"].default
    leakage: float = MOTOR["leakage"].default
    rotor_inertia: float = MOTOR["rotor_inertia"].default
    motor_volume: float = MOTOR["motor_volume"].default
    bulk_modulus: float = MOTOR["bulk_modulus"].default
    flow_rate: float = MOTOR["flow_rate"].default

    def __post_init__(self):
        for f in fields(self):
            object.__setattr__(self, f.name, MOTOR[f.name].check(getattr(self, f.name)))
        check_efficiency(self.displacement, self.torque_max, self.dp_max)

    @classmethod
    def from_dict(cls, table: dict, where: str = "[motor]") -> MotorParams:
        """From a preset's ``[motor]`` table (unknown keys refused, naming the allowed)."""
        bad = set(table) - set(PARAMS)
        if bad:
            raise ParameterError(f"{where} {sorted(bad)[0]}", "unknown key",
                                 "keys among " + ", ".join(PARAMS))
        return cls(**table)

    def with_(self, **kw) -> MotorParams:
        return replace(self, **kw)

    @property
    def a(self) -> float:
        """Torque per pressure eta V / (2 pi) = torque_max / dp_max [N m/Pa]."""
        return self.torque_max / self.dp_max

    @property
    def b(self) -> float:
        """Volume per radian V / (2 pi) [m3/rad]."""
        return self.displacement / (2.0 * math.pi)

    @property
    def efficiency(self) -> float:
        """eta = 2 pi torque_max / (V dp_max) [-]."""
        return self.a / self.b

    @property
    def free_speed(self) -> float:
        """Motor speed at no torque 2 pi Q / V [rad/s]."""
        return self.flow_rate / self.b

    @property
    def stall_torque(self) -> float:
        """The largest torque at a motor speed >= 0: min(torque_max, a Q / c_l) [N m]."""
        if self.leakage == 0.0:
            return self.torque_max
        return min(self.torque_max, self.a * self.flow_rate / self.leakage)

    def speed(self, torque: float) -> float:
        """The steady motor speed [rad/s] at ``torque`` [N m] (the speed-torque line, 0 at
        and above the stall torque)."""
        dp = torque / self.a
        if torque > self.torque_max:
            return 0.0
        return max(0.0, (self.flow_rate - self.leakage * dp) / self.b)

    def record(self, h: float, omega_r: float, dp: float, t_load: float,
               omega_s: float = 0.0) -> np.ndarray:
        """The record MO for communication step ``h`` [s] and the state (omega_r [rad/s],
        dp [Pa]) with the load ``t_load`` [N m] and the stator speed ``omega_s`` [rad/s]
        held."""
        return make_record(self.displacement, self.torque_max, self.dp_max, self.leakage,
                           self.rotor_inertia, self.motor_volume, self.bulk_modulus, h,
                           omega_r, dp, t_load, self.flow_rate, omega_s)


def check_efficiency(displacement: float, torque_max: float, dp_max: float) -> None:
    """torque_max <= V dp_max / (2 pi) (efficiency <= 1), else ParameterError."""
    top = displacement * dp_max / (2.0 * math.pi)
    if torque_max > top * (1.0 + 1e-12):
        raise ParameterError("torque_max", torque_max, f"in (0, displacement dp_max / (2 pi) "
                             f"= {fmt(top)}] N m (an efficiency <= 1)")


def stall_warning(motor: MotorParams, bit_torque: float) -> str | None:
    """The one-line warning when the motor cannot carry the bit's steady torque [N m]."""
    if bit_torque <= motor.stall_torque:
        return None
    return (f"warning: the motor's stall torque {motor.stall_torque:.6g} N m (min of "
            f"torque_max and a Q/c_l) is below the bit's steady torque {bit_torque:.6g} N m: "
            "the motor stalls")


def _expm(m: np.ndarray) -> np.ndarray:
    """exp(m) by scaling and squaring of a Taylor series (m small after balancing)."""
    nrm = float(np.abs(m).sum(axis=0).max())
    s = max(0, int(math.ceil(math.log2(nrm))) + 1) if nrm > 0.5 else 0
    x = m / 2.0 ** s
    out = np.eye(m.shape[0])
    term = np.eye(m.shape[0])
    for k in range(1, 20):
        term = term @ x / k
        out = out + term
    for _ in range(s):
        out = out @ out
    return out


def _prop(a_j: float, b_c: float, c_c: float, h: float, limit: bool) -> np.ndarray:
    """(Phi, Gam) flattened (8) of x' = A x + f over h with f held, A = [[0, a_j], [-b_c,
    -c_c]] below the limit ([[0, 0], [-b_c, -c_c]] at it: the torque is constant there)."""
    # balanced: x = D y, D = diag(1, s), s = sqrt(b_c / a_j) (the hydraulic mode's scale)
    s = math.sqrt(b_c / a_j)
    ab = np.array([[0.0, 0.0 if limit else a_j * s], [-b_c / s, -c_c]])
    aug = np.zeros((4, 4))
    aug[:2, :2] = ab * h
    aug[:2, 2:] = np.eye(2) * h
    e = _expm(aug)
    d = np.array([1.0, s])
    scale = d[:, None] / d[None, :]
    return np.concatenate([(e[:2, :2] * scale).ravel(), (e[:2, 2:] * scale).ravel()])


def make_record(displacement, torque_max, dp_max, leakage, rotor_inertia, motor_volume,
                bulk_modulus, h, omega_r, dp, t_load, flow_rate, omega_s=0.0) -> np.ndarray:
    """The record MO (:data:`N_MO` float64) of a motor for the step ``h`` [s]."""
    MO = np.zeros(N_MO)
    a = torque_max / dp_max
    b = displacement / (2.0 * math.pi)
    ch = motor_volume / bulk_modulus
    a_j, b_c, c_c = a / rotor_inertia, b / ch, leakage / ch
    MO[M_PU:M_PU + 8] = _prop(a_j, b_c, c_c, h, False)
    MO[M_PS:M_PS + 8] = _prop(a_j, b_c, c_c, h, True)
    MO[[M_A, M_B, M_PMAX, M_J, M_CH, M_CL, M_H]] = (a, b, dp_max, rotor_inertia, ch, leakage, h)
    MO[[M_W, M_P, M_TL, M_Q, M_WS]] = (omega_r, dp, t_load, flow_rate, omega_s)
    return MO


@njit(inline=True)
def motor_torque(MO):
    """The motor's torque T(dp) = a min(dp, dp_max) [N m]: on the rotor, and in reaction on
    the stator (the string's bottom)."""
    return MO[M_A] * min(MO[M_P], MO[M_PMAX])


@njit(inline=True)
def motor_step(MO, omega_s, t_load):
    """One communication step of the motor (the record's h) with the stator speed
    ``omega_s`` [rad/s], the load ``t_load`` [N m] and the flow MO[M_Q] [m3/s] held: the
    exact solution on the side of dp_max the step starts on (module docstring)."""
    w = MO[M_W]
    p = MO[M_P]
    o = M_PU
    tq = 0.0
    if p >= MO[M_PMAX]:
        o = M_PS
        tq = MO[M_A] * MO[M_PMAX]
    f0 = (tq - t_load) / MO[M_J]
    f1 = (MO[M_Q] + MO[M_B] * omega_s) / MO[M_CH]
    MO[M_W] = MO[o] * w + MO[o + 1] * p + MO[o + 4] * f0 + MO[o + 5] * f1
    MO[M_P] = MO[o + 2] * w + MO[o + 3] * p + MO[o + 6] * f0 + MO[o + 7] * f1
    MO[M_TL] = t_load
    MO[M_WS] = omega_s


__all__ = ["MotorParams", "PARAMS", "make_record", "motor_step", "motor_torque", "stall_warning",
           "check_efficiency", "N_MO", "M_W", "M_P", "M_TL", "M_Q", "M_WS", "M_A", "M_H", "M_PMAX"]
