"""What every bit-rock law shares: the kernel's common parameter slots and the law's record.

A bit-rock law is one unit (one module): the forces on the bit, its contact rule and stick
decision (the modes of the bit, their events and transitions), the Jacobians and saltation
matrices the analyzers need, its parameters with units and ranges, and the map from them to
the kernel's parameter vector. The coupled model (the BHA on its torsional spring, the delay
of the depth of cut, the rock surface; :mod:`fmu_drill.numerics.coupled_model`) runs any law
through the one engine. Laws are found through a pluggy hook (:mod:`.hookspec`); the
built-ins, ``rgd`` (Richard, Germay and Detournay: cutting with a delayed depth of cut and a
set-valued frictional contact) and ``velocity-weakening`` (a frictional bit at a constant
weight with Stribeck-type friction), are registered exactly like third-party ones.

The kernel functions of a law (numba-compiled in the host, plain Python inside an FMU) are the
attributes of its ``kernel`` module listed in :data:`KERNEL_FUNCTIONS`, beside the constant
``DELAYED`` (True when the forces read the delayed history: the depth of cut); their
contracts are in docs/architecture.md ("Add a bit-rock law") and the RGD law's docstrings.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from types import ModuleType

from ...ranges import Range

# -- the kernel's parameter vector P: slots every law shares, then the law's own ------------
(P_OM0, P_V0, P_N, P_TAUN0, P_DELTA0, P_H, P_BOUND, P_EPS, P_ETA, P_TAUS, P_FROZEN, P_OMTOP,
 P_WIN, P_HMAX, P_LAG) = range(15)
P_LAW = 15  # the law's first slot
"""Common slots (dimensionless, MODEL.md section 2): omega0 (steady speed), v0 (steady rate of
penetration), n (blades: the delay is the time of 2 pi/n of rotation), tau_n0 = 2 pi/(n
omega0), delta0 (steady depth of cut), h (grid step), bound (|state| declared unbounded),
eps/eta/tau_s (settings of the smoothed and switch treatments), frozen (constant delay, no stick
or lift-off), omega_top and w_in (held inputs: top speed, extra weight on bit), h_max (step
cap), lag = 2 pi/n (the angle of the delay, set by the integrator: :func:`complete`)."""


def complete(P):
    """Fill the slots derived from the others (the integrator calls it on a law's vector)."""
    P[P_LAG] = 2.0 * 3.141592653589793 / P[P_N]
    return P

def rest_history(p):
    """s -> (u, u', phi, phi') on s <= 0 of a bit at rest (Phi' = U' = 0) with the string at
    the steady torque at s = 0 (u(0) = phi(0) = 0): the start-up of drilling, the top drive
    turning a bit that has not moved yet. For a law whose forces read no delayed value
    (``DELAYED`` False): with the bit at rest there is no angle 2 pi/n back to take a delay
    from."""
    import numpy as np

    def hist(s):
        s = np.asarray(s, dtype=float)
        return -p.v0 * s, -p.v0 + 0.0 * s, -p.omega0 * s, -p.omega0 + 0.0 * s

    return hist


KERNEL_FUNCTIONS = ("accelerations", "bit_forces", "mode_event", "event_value", "event_tol",
                    "transition", "initial_mode", "max_step", "held", "off_bottom")
"""The njit functions a law's kernel module defines (called by the coupled model):

* ``accelerations(mode, up, phip, phi, phit, D, P) -> (u'', phi'')``
* ``bit_forces(mode, up, phip, D, phi, phit, P) -> (W, T)`` over the scales (W_scale, C)
* ``mode_event(mode, method, j, P) -> event type`` (-1 past the mode's last event)
* ``event_value(et, mode, method, up, phip, phi, phit, D, P)`` (an event where it falls
  through 0)
* ``event_tol(P)`` (location tolerance of the event functions)
* ``transition(et, mode, method, up, D, P) -> (new mode, snapped u' or nan)``
* ``initial_mode(method, up, phip, D, P)``
* ``max_step(mode, up, P)`` (a mode's step limit; inf: none)
* ``held(mode)``: 0 free, 1 bit held (rotation and axial motion), 2 rotation held only
* ``off_bottom(mode)``: the bit is off the rock (the rock surface is carried over)."""


@dataclass(frozen=True)
class BitLaw:
    """One bit-rock law, as the registry lists it (``fmu-drill laws``).

    name: the word users give (``--law``, ``[preset] law``, the DrillBit FMU's law);
    summary: one line; kernel: the module with the njit functions of
    :data:`KERNEL_FUNCTIONS`; parameters: its SI parameters (the one range table's rows:
    unit, bounds, description), beside the BHA ones every law has (``BHA``); methods: the
    friction treatments it supports; si_class, dim_class: its parameter classes (SI and
    dimensionless; ``si.to_dimensionless()``, with the scales t_star, L_star, V0, T0,
    W_scale); param_vector(dim, h, bound, eps, eta, tau_s, frozen) -> P; default_step(dim),
    default_history(dim) (a callable s -> (u, u', phi, phi') on s <= 0), default_bound(dim),
    fast_rate(dim) (the fastest angular frequency of its dynamics: the sampling of metrics);
    jacobians(mode, up, phip, D, omega_d, vel_d, P) -> (A, B, Bu); saltation(mode_from, mode_to,
    dim) -> S (4x4); mode_names, event_names (by event type), stuck_modes,
    off_bottom_modes, slip_modes (on bottom,
    turning); origin: where it came from (the registry sets it).
    """

    name: str
    summary: str
    kernel: ModuleType
    parameters: dict[str, Range]
    methods: tuple[str, ...]
    si_class: type
    dim_class: type
    param_vector: Callable
    default_step: Callable
    default_history: Callable
    default_bound: Callable
    fast_rate: Callable
    jacobians: Callable
    saltation: Callable
    mode_names: tuple[str, ...]
    event_names: tuple[str, ...]
    stuck_modes: tuple[int, ...]
    off_bottom_modes: tuple[int, ...]
    slip_modes: tuple[int, ...]
    sources: tuple[str, ...] = ()  # files of the kernel (cache keys of compiled instances)
    origin: str = field(default="", compare=False)

    def describe(self) -> dict:
        """The JSON record of ``fmu-drill laws --json``."""
        return {"name": self.name, "summary": self.summary, "origin": self.origin,
                "methods": list(self.methods),
                "parameters": [describe_range(r) for r in {**self.parameters, **BHA}.values()]}


def describe_range(r: Range) -> dict:
    return {"name": r.shown, "unit": r.unit, "min": r.lo, "max": r.hi,
            "min_open": r.lo_open, "max_open": r.hi_open, "integer": r.integer,
            "default": r.default, "description": r.description}


def _bha() -> dict[str, Range]:
    from ...ranges import SI

    return {k: SI[k] for k in ("I", "M", "C", "W0", "Omega0")}


BHA = _bha()
"""The SI parameters of the BHA and the operation, common to every law: I [kg m2] inertia,
M [kg] mass, C [N m/rad] torsional stiffness of the string, W0 [N] weight on bit, Omega0
[rad/s] steady speed."""
