"""Torsional and axial waves along a drill string of sections: the resumable stepper.

One stepper for a *wave family* (``kind`` "torsional": angular velocity and torque; "axial":
axial velocity and compressive force, the same equations with c_a, Z_a, k_a; physics/string.py):
below, omega and T stand for the family's velocity and force. :class:`DrillStringModel` holds
the two families of one string (the DrillString FMU's core and the in-process system's).

Discretisation (docs/string.md): the Riemann invariants a = omega + T/Z (down, +c) and
b = omega - T/Z (up, -c) on finite volumes aligned with the sections, upwind, at a CFL number
of 1 in every section: section i has N_i = round(L_i/(c_i dt)) cells of length c_i dt, so one
step of length dt moves every wave by exactly one cell (the upwind update is then an exact
shift: travel time N_i dt, no numerical diffusion or dispersion). At a face between sections
the two arriving waves scatter with the exact junction conditions (continuity of omega and T):

    omega_j = (Z1 a1 + Z2 b2)/(Z1 + Z2),  b1 = 2 omega_j - a1,  a2 = 2 omega_j - b2

(torque-wave reflection (Z2 - Z1)/(Z2 + Z1)). Boundaries: top either an imposed angular
velocity (outgoing a = 2 omega_top - b; output the torque Z (omega_top - b)) or an imposed
torque; bottom an imposed torque T_b on an end inertia J_B (trapezoidal rule, exact-energy for
the linear lumped mass) or, J_B = 0, directly (outgoing b = a - 2 T_b/Z; output
omega = a - T_b/Z), or an imposed velocity v_b (outgoing b = 2 v_b - a; output the force
T = Z (a - v_b): the axial string's bottom, driven by the bit's axial velocity).
Distributed damping -k omega: operator splitting, omega multiplied by
exp(-k dt) in every cell after the shift (exact for the damping part; the torque is untouched).

A communication step that is not a multiple of dt ends with one upwind step at CFL = h/dt < 1
(stable, first order, it smears a wave a little; at CFL 1 nothing smears).

The step itself is :mod:`.string_stepper` (one definition: this class, the fused
drilling-system loop and the DrillString FMU run it); a model keeps its cells in the
stepper's flat arrays ``F``, ``I`` (rings between steps: :attr:`StringModel.a` and
:attr:`StringModel.b` rotate them back to the logical layout when read). Section lengths are
rounded to whole cells (error at most c dt/2 per section):
:attr:`StringModel.represented_lengths`.
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import ParameterError, check_finite, check_int, check_positive
from ..physics.string import DrillString, WaveLine, hook_load
from . import string_friction as SF
from . import string_stepper as W
from .string_stepper import (
    BOT_TORQUE,
    BOT_VELOCITY,
    I_SRC,
    N_S,
    N_U,
    S_OMB,
    S_T,
    TOP_TORQUE,
    TOP_VELOCITY,
    U_OMBOT,
    U_OMTOP,
    U_TBOT,
    U_TTOP,
)

TOP_KINDS = {"velocity": TOP_VELOCITY, "torque": TOP_TORQUE, "force": TOP_TORQUE}
BOTTOM_KINDS = {"torque": BOT_TORQUE, "force": BOT_TORQUE, "velocity": BOT_VELOCITY}

OUTPUT_UNITS = {"torque_top": "N m", "omega_top": "rad/s", "phi_top": "rad",
                "omega_bottom": "rad/s", "phi_bottom": "rad", "torque_bottom": "N m",
                "twist": "rad"}
OUTPUT_NAMES = tuple(OUTPUT_UNITS)


def cells_for(lines: tuple[WaveLine, ...], dt: float) -> np.ndarray:
    """Cells per section at CFL 1 for the step dt: round(L/(c dt)), at least 1."""
    return np.array([max(1, int(round(ln.travel_time / dt))) for ln in lines], dtype=np.int64)


def _held(slot: int, doc: str) -> property:
    """A held input of the model, stored in the line's U (the stepper reads it there)."""

    def get(self) -> float:
        return float(self.U[slot])

    def put(self, v: float) -> None:
        self.U[slot] = v

    return property(get, put, doc=doc)


class StringModel:
    """The drill string as a resumable stepper (the core the DrillString FMU wraps).

    string: :class:`~fmu_drill.physics.string.DrillString`; dt [s]: internal step = the
    travel time of one cell (give ``dt`` or ``cells``, the total cell count: dt = L/c / cells
    summed over the sections); kind: "torsional" or "axial" (same equations with E, A);
    top: "velocity" (imposed angular velocity, output the top torque) or "torque".

    Inputs (held over each :meth:`advance`): omega_top [rad/s] (or torque_top [N m] with
    top = "torque") and torque_bottom [N m] (the bit model's string torque). Outputs
    (:data:`OUTPUT_NAMES`, from the state and the current inputs): torque_top [N m],
    omega_top [rad/s], phi_top [rad], omega_bottom [rad/s], phi_bottom [rad],
    torque_bottom [N m], twist = phi_top - phi_bottom [rad]. With J_B = 0 the bottom speed
    depends directly on torque_bottom, and the top torque on omega_top (feedthrough).

    bottom: "torque" (imposed torque torque_bottom, output omega_bottom) or "velocity"
    (imposed velocity omega_bottom_in, output the force torque_bottom Z (a - v_b): the axial
    string on the bit). "force" is a synonym of "torque" for either end.

    A string of zero length (no cells) passes through: omega_bottom = omega_top,
    torque_top = torque_bottom (with an imposed bottom velocity: omega_top = that velocity and
    torque_bottom = the imposed top torque; both ends imposed velocities is refused).
    """

    OUTPUT_NAMES = OUTPUT_NAMES
    OUTPUT_UNITS = OUTPUT_UNITS
    omega_top = _held(U_OMTOP, "imposed top speed [rad/s] (top = 'velocity')")
    torque_top_in = _held(U_TTOP, "imposed top torque [N m] (top = 'torque')")
    torque_bottom = _held(U_TBOT, "imposed bottom torque [N m] (bottom = 'torque')")
    omega_bottom_in = _held(U_OMBOT, "imposed bottom speed [rad/s] (bottom = 'velocity')")

    def __init__(self, string: DrillString, dt: float | None = None, cells: int | None = None,
                 kind: str = "torsional", top: str = "velocity", bottom: str = "torque",
                 cell_terms: tuple[int, int] = (0, 0), friction: bool = False):
        if not isinstance(string, DrillString):
            raise ParameterError("string", type(string).__name__, "a DrillString")
        if top not in TOP_KINDS:
            raise ParameterError("top", top, "'velocity' or 'torque' ('force')")
        if bottom not in BOTTOM_KINDS:
            raise ParameterError("bottom", bottom, "'torque' ('force') or 'velocity'")
        self.string = string
        self.kind = kind
        self.top_kind = TOP_KINDS[top]
        self.bottom_kind = BOTTOM_KINDS[bottom]
        self.lines = string.lines(kind)
        if (not self.lines and self.top_kind == TOP_VELOCITY
                and self.bottom_kind == BOT_VELOCITY):
            raise ParameterError("bottom", bottom, "'torque' for a string of zero length with "
                                 "an imposed top velocity (both ends cannot be imposed)")
        tt = sum(ln.travel_time for ln in self.lines)
        if cells is not None:
            cells = check_int("cells", cells, 1, 10**6)
            if not self.lines:
                raise ParameterError("cells", cells, "None for a string of zero length")
            dt = tt / cells
        if dt is None:
            raise ParameterError("dt", None, "a step > 0 s (or give cells)")
        self.dt = check_positive("dt", dt, "s")
        # the end inertia (axial: an end mass [kg]) has no role under an imposed bottom velocity
        self.jb = float(string.end_inertia) if self.bottom_kind == BOT_TORQUE else 0.0
        self.cells_per_section = cells_for(self.lines, self.dt) if self.lines else np.zeros(
            0, dtype=np.int64)
        n = int(self.cells_per_section.sum())
        self.n = n
        cnt = self.cells_per_section
        self.Z = np.repeat([ln.Z for ln in self.lines], cnt).astype(float)  # per cell
        self.k = np.repeat([ln.damping for ln in self.lines], cnt).astype(float)
        ncp, ncs = (check_int(f"cell_terms[{i}]", v, 0, 64) for i, v in enumerate(cell_terms))
        self.friction = bool(friction)
        if self.friction:  # the wall friction's rows first (string_friction; off until set)
            ncp, ncs = ncp + SF.N_CP, ncs + SF.N_CS
        self.F, self.I = W.new_line(cnt, [ln.Z for ln in self.lines],
                                    [ln.damping for ln in self.lines], self.dt, self.jb,
                                    self.top_kind, self.bottom_kind, ncp, ncs,
                                    face_map=self.friction)
        g = W.geometry(self.I)
        # per-cell terms (string_stepper.cell_source): parameters and state per cell, in
        # logical order (rows x cells); none today
        self.cell_params = self.F[g[W.G_CP]:g[W.G_CS]].reshape(ncp, n)
        self.cell_state = self.F[g[W.G_CS]:g[W.G_CS] + ncs * n].reshape(ncs, n)
        self.damped = bool(np.any(self.k > 0))
        self.A, self.B = self.F[n:2 * n], self.F[2 * n:3 * n]  # (logical after _logical)
        self.S, self.U = np.split(self.F[W.N_AB * n:W.N_AB * n + N_S + N_U], [N_S])
        self.R = self.I[g[W.G_R]:g[W.G_R] + 1]  # (the windows' offset)
        self._V = np.zeros(len(OUTPUT_NAMES))
        self.use_kernel(None)

    def use_kernel(self, kernel) -> None:
        """Step with ``kernel`` = (advance, outputs, logical), the stepper's flat entry points
        compiled ahead of time (:mod:`.string_aot`, inside the FMU), or None: this process's
        (numba-compiled, or plain Python with numba off)."""
        self._advance, self._outputs, self._logical = kernel or (
            W.advance_to, W.outputs, W.to_logical)

    # -- geometry ----------------------------------------------------------------------
    @property
    def section_offsets(self) -> np.ndarray:
        """First cell of each section."""
        return self.I[W.I_OFF:W.I_OFF + self.cells_per_section.size].copy()

    @property
    def cells(self) -> int:
        return self.n

    @property
    def represented_lengths(self) -> np.ndarray:
        """Section lengths as discretised, N_i c_i dt [m] (the true ones rounded to cells)."""
        return np.array([m * ln.c * self.dt for m, ln in
                         zip(self.cells_per_section, self.lines, strict=True)])

    @property
    def travel_time(self) -> float:
        """Top-to-bottom travel time of the discretised string, N dt [s]."""
        return self.n * self.dt

    @property
    def t(self) -> float:
        return float(self.S[S_T])

    # -- the cells in the logical layout -------------------------------------------------
    def _logical_cells(self) -> None:
        if self.R.any():
            self._logical(self.F, self.I)

    @property
    def a(self) -> np.ndarray:
        """Invariant a per cell, top to bottom: a view of the state, valid until the next
        step (reading it rotates the rings back to the logical layout)."""
        self._logical_cells()
        return self.A

    @property
    def b(self) -> np.ndarray:
        """Invariant b per cell, top to bottom (as :attr:`a`)."""
        self._logical_cells()
        return self.B

    @property
    def face_positions(self) -> np.ndarray:
        """Position [m] of every cell boundary from the top in the discretised lengths
        (n + 1 values: 0, the faces between cells, the bottom); face j of the wall friction
        (between cells j-1 and j) is entry j."""
        dx = np.concatenate([np.full(m, ln.c * self.dt) for m, ln in
                             zip(self.cells_per_section, self.lines, strict=True)]) \
            if self.n else np.zeros(0)
        return np.concatenate([[0.0], np.cumsum(dx)])

    def set_wall_friction(self, params: np.ndarray | None) -> None:
        """Switch the wall friction on with the rows of :func:`.string_friction.
        face_parameters` (or off with None); the face state is reset to rest."""
        if not self.friction:
            raise ParameterError("friction", False, "True when the model is made (its rows "
                                 "are allocated then)")
        if params is None:
            self.I[W.I_FRIC] = 0
            return
        params = np.asarray(params, dtype=float)
        if params.shape != (SF.N_CP, self.n):
            raise ParameterError("params", params.shape, f"({SF.N_CP}, {self.n})")
        m = params[SF.CP_MAP, 1:]  # (the exchange's integer map: whole indices >= 0)
        if not np.array_equal(m, np.clip(np.round(m), 0, 2**31 - 1)):
            raise ParameterError("params", "the map row", "whole face indices >= 0")
        self.cell_params[:SF.N_CP] = params
        W.face_map(self.I)[1:self.n] = m.astype(np.uint32)
        self.cell_state[:SF.N_CS] = 0.0
        self.I[W.I_FRIC] = 1 if self.n > 1 else 0

    @property
    def friction_work(self) -> float:
        """Work dissipated by the wall friction since the start [J] (0 without friction)."""
        return float(self.cell_state[SF.CS_FORCE, 0]) if self.friction else 0.0

    def set_source(self, on: bool) -> None:
        """Call the stepper's per-cell source hook (:func:`.string_stepper.cell_source`, with
        :attr:`cell_params` and :attr:`cell_state`) for every cell in every step (off by
        default; the hook is a no-op today)."""
        self.I[I_SRC] = 1 if on else 0

    # -- inputs, stepping --------------------------------------------------------------
    def set_inputs(self, omega_top: float | None = None, torque_bottom: float | None = None,
                   torque_top: float | None = None, omega_bottom: float | None = None) -> None:
        """Boundary inputs: omega_top [rad/s] (top = "velocity"), torque_top [N m]
        (top = "torque"), torque_bottom [N m] (bottom = "torque"), omega_bottom [rad/s]
        (bottom = "velocity"); None keeps the current value."""
        if omega_top is not None:
            self.omega_top = check_finite("omega_top", omega_top)
        if torque_top is not None:
            self.torque_top_in = check_finite("torque_top", torque_top)
        if torque_bottom is not None:
            self.torque_bottom = check_finite("torque_bottom", torque_bottom)
        if omega_bottom is not None:
            self.omega_bottom_in = check_finite("omega_bottom", omega_bottom)

    @property
    def bottom_value(self) -> float:
        """The imposed bottom value: torque_bottom or, bottom = "velocity", omega_bottom_in."""
        return self.omega_bottom_in if self.bottom_kind == BOT_VELOCITY else self.torque_bottom

    def advance(self, t_end: float) -> None:
        """Integrate to ``t_end`` [s] with the inputs held (steps of dt, then one of CFL < 1
        for a remainder; a span within 1e-6 dt of a whole number of steps is that number of
        exact steps, so the round-off of long times never adds a spurious partial step)."""
        self.check_t_end(t_end)
        self._advance(self.F, self.I, float(t_end))

    def check_t_end(self, t_end: float) -> None:
        """ParameterError unless ``t_end`` [s] is finite and not before the current time."""
        t = float(self.S[S_T])
        if not (math.isfinite(t_end) and t_end >= t - 1e-12 * (1.0 + abs(t))):
            raise ParameterError("t_end", t_end, f"finite and >= the current time {t:.12g} s")

    def torque_top(self) -> float:
        """Top torque [N m] now (the first output)."""
        return self.output_values()[0]

    def omega_bottom(self) -> float:
        """Bottom angular velocity [rad/s] now."""
        return self.output_values()[3]

    def torque_bottom_out(self) -> float:
        """Bottom torque [N m] (axial: the force on the bit [N]) now: the input, or with an
        imposed bottom velocity Z (a - v_b) of the arriving a (the top torque for a string of
        zero length)."""
        return self.output_values()[5]

    # -- outputs -----------------------------------------------------------------------
    def output_values(self) -> tuple[float, ...]:
        """Outputs in the order of :data:`OUTPUT_NAMES` (state and current inputs;
        :func:`.string_stepper.outputs`)."""
        self._outputs(self.F, self.I, self._V)
        return tuple(self._V.tolist())

    def outputs(self) -> dict[str, float]:
        return dict(zip(OUTPUT_NAMES, self.output_values(), strict=True))

    def profile(self) -> dict[str, np.ndarray]:
        """Cell centres x [m] (discretised lengths), omega [rad/s] and torque [N m]."""
        dx = np.concatenate([np.full(m, ln.c * self.dt) for m, ln in
                             zip(self.cells_per_section, self.lines, strict=True)]) \
            if self.n else np.zeros(0)
        x = np.cumsum(dx) - 0.5 * dx
        a, b = self.a, self.b
        return {"x": x, "omega": 0.5 * (a + b), "torque": 0.5 * self.Z * (a - b)}

    def energy(self) -> float:
        """Stored energy [J]: sum Z dt (a^2 + b^2)/4 over the cells + J_B omega_B^2/2."""
        a, b = self.a, self.b
        e = 0.25 * self.dt * float(np.sum(self.Z * (a**2 + b**2)))
        return e + 0.5 * self.jb * float(self.S[S_OMB]) ** 2

    # -- initial state -----------------------------------------------------------------
    def set_steady(self, omega: float, torque_bottom: float, other: float = 0.0) -> None:
        """Steady rotation at ``omega`` [rad/s] against ``torque_bottom`` [N m]: the torque
        grows upwards by the damping drag k rho J omega per metre (continuum profile) and,
        with wall friction on, by each face's kinetic friction along the combined slip with
        the other family moving at ``other`` (its speed: axial [m/s] for torsion, angular
        [rad/s] for the axial family); the inputs are set to match (omega_top,
        torque_bottom; torque_top for top = "torque")."""
        omega = check_finite("omega", omega)
        other = check_finite("other", other)
        torque_bottom = check_finite("torque_bottom", torque_bottom)
        self.set_inputs(omega_top=omega, torque_bottom=torque_bottom, omega_bottom=omega)
        self.S[S_OMB] = omega
        if self.n == 0:
            self.torque_top_in = torque_bottom
            return
        # drag per cell k rho J c dt omega = k Z dt omega; torque at a cell centre
        drag = self.k * self.Z * self.dt * omega
        below = np.cumsum(drag[::-1])[::-1] - 0.5 * drag
        T = torque_bottom + below
        wall = 0.0
        if self.friction and self.I[W.I_FRIC]:
            carried = self._steady_friction(omega, other)
            if self.jb > 0.0 and omega != 0.0:  # the end inertia's own contact, sliding
                end = math.copysign(float(self.cell_params[SF.CP_CAPD, 0]), omega)
                carried = carried + end
            T = T + carried
            wall = float(carried[0])
        self.a[:] = omega + T / self.Z
        self.b[:] = omega - T / self.Z
        self.torque_top_in = float(torque_bottom + drag.sum()) + wall

    def _steady_friction(self, omega: float, other: float) -> np.ndarray:
        """The wall friction carried below each cell in steady sliding (the face state set
        to it): face j's kinetic capacity along the combined slip, summed over the faces
        below the cell."""
        P = self.cell_params
        C = self.cell_state
        u = omega * P[SF.CP_SELF]
        v = other * P[SF.CP_OTHER]
        s = np.hypot(u, v)
        cap = P[SF.CP_CAPD].copy()
        vs = P[SF.CP_ZW_L, 0]
        if vs > 0.0:
            cap += (P[SF.CP_CAPS] - cap) * np.exp(-s / vs)
        f = np.where(s > 0.0, cap * np.abs(u) / np.where(s > 0.0, s, 1.0), 0.0)
        f = np.sign(omega) * f
        f[0] = 0.0
        C[SF.CS_W, 1:] = omega
        C[SF.CS_FORCE, 1:] = f[1:]
        C[SF.CS_VO, 1:] = other
        # the torque of cell j carries the faces j+1 .. n-1 below it
        return np.concatenate([np.cumsum(f[::-1])[::-1][1:], [0.0]])

    # -- state (complete: every cell) ---------------------------------------------------
    @property
    def state_size(self) -> int:
        return 2 * self.n + N_S + N_U + self.cell_state.size

    def get_state(self) -> np.ndarray:
        """A copy of the whole state: a, b, (omega_B, phi_top, phi_bottom, t), the inputs
        (omega_top, torque_top, torque_bottom, omega_bottom), the per-cell state (if any)."""
        return np.concatenate([self.a, self.b, self.S, self.U, self.cell_state.ravel()])

    def set_state(self, x) -> None:
        x = np.asarray(x, dtype=float)
        if x.shape != (self.state_size,):
            raise ParameterError("state", x.shape, f"a vector of {self.state_size} values "
                                 f"(this string has {self.n} cells)")
        n = self.n
        self.a[:] = x[:n]
        self.b[:] = x[n:2 * n]
        self.S[:] = x[2 * n:2 * n + N_S]
        self.U[:] = x[2 * n + N_S:2 * n + N_S + N_U]
        self.cell_state.ravel()[:] = x[2 * n + N_S + N_U:]

    def to_bytes(self) -> bytes:
        return self.get_state().tobytes()

    def from_bytes(self, data: bytes) -> None:
        self.set_state(np.frombuffer(data, dtype=float))

    # -- linear analysis ---------------------------------------------------------------
    def linear_map(self):
        """Sparse matrix A of one step with zero inputs: x_{n+1} = A x_n, x = (a, b[, omega_B])
        (zero top velocity or torque, zero bottom torque). The state is left unchanged."""
        from scipy import sparse

        saved = self.get_state()
        n = self.n
        dim = 2 * n + (1 if self.jb > 0 else 0)
        rows, cols, vals = [], [], []
        try:
            for j in range(dim):
                self.set_state(np.zeros(self.state_size))
                if j < n:
                    self.a[j] = 1.0
                elif j < 2 * n:
                    self.b[j - n] = 1.0
                else:
                    self.S[S_OMB] = 1.0
                W.steps(self.F, self.I, 1)
                col = np.concatenate([self.a, self.b, self.S[S_OMB:S_OMB + 1]])[:dim]
                nz = np.nonzero(col)[0]
                rows.extend(nz.tolist())
                cols.extend([j] * nz.size)
                vals.extend(col[nz].tolist())
        finally:
            self.set_state(saved)
        return sparse.csr_matrix((vals, (rows, cols)), shape=(dim, dim))


HOOKS = ("load", "velocity")
AXIAL_OUTPUT_UNITS = {"force_bottom": "N", "hook_load": "N", "velocity_top": "m/s",
                      "velocity_bottom": "m/s", "z_top": "m", "z_bottom": "m",
                      "shortening": "m", "force_top": "N"}
AXIAL_OUTPUT_NAMES = tuple(AXIAL_OUTPUT_UNITS)


class DrillStringModel:
    """The two wave families of one drill string: :attr:`torsion` and :attr:`axial`
    (:class:`StringModel` each, the same stepper; the core of the DrillString FMU and of the
    in-process drilling system).

    Torsion: top imposed angular velocity (the top drive), bottom imposed torque (the bit
    model's string torque). Axial (x down, v > 0 down, F compressive, gravity removed, see
    physics/string.py): bottom imposed velocity (the bit's axial velocity, the bit model's
    U'), output the force on the bit (the weight on bit transmitted through the lowest cell);
    top ``hook``:

    * "load" (default): hook load held, i.e. the dynamic force at the top is zero: the top
      force stays at its initial steady value (:meth:`set_steady`); a string of zero length
      then passes that force to the bit unchanged, which is today's constant-W0 bit model;
    * "velocity": hook velocity held (input ``velocity_hook`` [m/s], the rate at which the
      driller lowers the string); the mean weight on bit then follows the difference between
      that rate and the bit's rate of penetration.

    dt [s] (or cells: the torsional cell count) is the step of both families (CFL 1 each:
    the axial family has its own cells, L/(c_a dt) per section).
    """

    AXIAL_OUTPUT_NAMES = AXIAL_OUTPUT_NAMES

    def __init__(self, string: DrillString, dt: float | None = None, cells: int | None = None,
                 hook: str = "load", friction: bool = False):
        if hook not in HOOKS:
            raise ParameterError("hook", hook, "'load' (hook load held) or 'velocity'")
        self.hook = hook
        self.torsion = StringModel(string, dt=dt, cells=cells, friction=friction)
        self.dt = self.torsion.dt
        self.axial = StringModel(string, dt=self.dt, kind="axial",
                                 top="force" if hook == "load" else "velocity",
                                 bottom="velocity", friction=friction)
        self.string = string
        self.friction = bool(friction)

    @property
    def cells(self) -> tuple[int, int]:
        """(torsional, axial) cell counts."""
        return self.torsion.n, self.axial.n

    def set_inputs(self, omega_top: float | None = None, torque_bottom: float | None = None,
                   velocity_bottom: float | None = None,
                   velocity_hook: float | None = None) -> None:
        """omega_top [rad/s], torque_bottom [N m], velocity_bottom [m/s] (the bit's axial
        velocity), velocity_hook [m/s] (hook = "velocity"); None keeps a value."""
        self.torsion.set_inputs(omega_top=omega_top, torque_bottom=torque_bottom)
        self.axial.set_inputs(omega_bottom=velocity_bottom, omega_top=velocity_hook)

    def advance(self, t_end: float) -> None:
        """Both families to ``t_end`` [s]; with wall friction on, each family's face speeds
        then go to the other's faces (the combined slip of the next advance)."""
        self.torsion.advance(t_end)
        self.axial.advance(t_end)
        if self.friction and self.torsion.I[W.I_FRIC] and self.axial.I[W.I_FRIC]:
            W.exchange_lines(self.torsion.F, self.torsion.I, self.axial.F, self.axial.I)

    @property
    def friction_work(self) -> float:
        """Work dissipated by the wall friction, both families [J]."""
        return self.torsion.friction_work + self.axial.friction_work

    def set_steady(self, omega: float, torque_bottom: float, velocity: float = 0.0,
                   force_bottom: float = 0.0) -> None:
        """Steady drilling: rotation at omega [rad/s] with the bottom torque [N m], axial
        motion at ``velocity`` [m/s] (the rate of penetration) with ``force_bottom`` [N] on
        the bit (the weight on bit); the held hook load (or velocity) is set to match."""
        self.torsion.set_steady(omega, torque_bottom, other=velocity)
        self.axial.set_steady(velocity, force_bottom, other=omega)

    def force_bottom(self) -> float:
        """Force on the bit [N] now (from the state and the current bottom velocity)."""
        return self.axial.torque_bottom_out()

    def axial_values(self) -> tuple[float, ...]:
        """The axial outputs in the order of :data:`AXIAL_OUTPUT_NAMES`."""
        ft, vt, zt, vb, zb, fb, _ = self.axial.output_values()
        return (fb, hook_load(self.string, ft), vt, vb, zt, zb, zt - zb, ft)

    def outputs(self) -> dict[str, float]:
        return {**self.torsion.outputs(),
                **dict(zip(AXIAL_OUTPUT_NAMES, self.axial_values(), strict=True))}

    def energy(self) -> float:
        """Stored wave energy of both families [J]."""
        return self.torsion.energy() + self.axial.energy()

    @property
    def state_size(self) -> int:
        return self.torsion.state_size + self.axial.state_size

    def get_state(self) -> np.ndarray:
        """Every cell of both families, their scalar states and held inputs."""
        return np.concatenate([self.torsion.get_state(), self.axial.get_state()])

    def set_state(self, x) -> None:
        x = np.asarray(x, dtype=float)
        if x.shape != (self.state_size,):
            raise ParameterError("state", x.shape, f"a vector of {self.state_size} values "
                                 f"({self.torsion.n} torsional and {self.axial.n} axial cells)")
        k = self.torsion.state_size
        self.torsion.set_state(x[:k])
        self.axial.set_state(x[k:])

    def to_bytes(self) -> bytes:
        return self.get_state().tobytes()

    def from_bytes(self, data: bytes) -> None:
        self.set_state(np.frombuffer(data, dtype=float))


def modes(model: StringModel, count: int = 5) -> np.ndarray:
    """First ``count`` natural frequencies [Hz] of the discretised string: eigenvalues z of
    its one-step map, f = Im(log z)/(2 pi dt) > 0 (damped frequencies when k_t > 0; the
    rigid-body mode of a free string, 0 Hz, left out)."""
    count = check_int("count", count, 1, 1000)
    if model.n == 0:
        raise ParameterError("cells", 0, "at least one cell (a string of positive length)")
    A = model.linear_map()
    dim = A.shape[0]
    if dim <= 600:
        z = np.linalg.eigvals(A.toarray())
    else:
        from scipy.sparse.linalg import eigs

        k = min(dim - 2, 2 * count + 8)
        # a fixed start vector: ARPACK's default is random, which made the frequencies (and
        # what is tuned to them, e.g. SoftSpeed's f_t) differ in the last digits run to run
        z = eigs(A.tocsc(), k=k, sigma=1.0 + 1e-9, which="LM", return_eigenvectors=False,
                 v0=np.full(dim, 1.0 / math.sqrt(dim)))
    s = np.log(z.astype(complex)) / model.dt
    f = s.imag / (2 * math.pi)
    nyq = 0.5 / model.dt
    f = np.sort(f[f > 1e-9 * nyq])
    # conjugate pairs give each frequency once with f > 0; drop near-duplicates
    return f[:count]


__all__ = ["StringModel", "DrillStringModel", "modes", "cells_for", "OUTPUT_NAMES",
           "OUTPUT_UNITS", "TOP_KINDS", "BOTTOM_KINDS", "AXIAL_OUTPUT_NAMES",
           "AXIAL_OUTPUT_UNITS", "HOOKS"]
