"""The Gauss-Seidel coupling of top drive, string and bit: one compiled definition.

The loop ``system_steps`` (built by :func:`kernel`) takes communication steps of the
drilling system, each in the order of the three-FMU master: the top drive
(:func:`fmu_drill.physics.topdrive.topdrive_step`) with the string's top torque of the last
step, the torsional string with the new top speed (:func:`.string_stepper.advance_to`), the
bit's top-speed input from the string's bottom speed, the axial string with the bit's axial
velocity of the last step and the bit's weight from the force of its lowest cell
(``coupled_kernel.set_weight``), the bit (``coupled_kernel.advance``), then the bit's torque
and axial velocity into the strings (``drillbit_model.output_row``) and the string's new top
torque; with a mud motor (``IS[I_MOTOR]``, its record MO: :mod:`fmu_drill.physics.mud_motor`)
the motor steps after the strings with the string's bottom speed, the bit takes the rotor's
speed, and the string's bottom takes the motor's torque instead of the bit's; it records
every ``every``-th step. :class:`.drilling_system.DrillingSystem` calls
that loop for a whole run (``run``) and for one step (``step_once``, and
``run(..., fused=False)`` step by step), so the coupling exists once.

State in per-component records (numba tuples of arrays, updated in place):

* :data:`TopDriveRec` ``(X, Q, ctrl)``: X the top drive's state in ``TopDrive.get_state``
  order, Q its parameters (:data:`Q_SP` ...), ctrl the controller index;
* the torsional and the axial string: ``(F, I)``, the flat arrays of a
  :mod:`.string_stepper` line (cells, scalar state, held inputs);
* :data:`BitRec`: the bit integrator's buffers (``CoupledIntegrator.buffers``), its SI scales
  (``DrillBitModel.sc``) and a row for its outputs (``drillbit_model.output_row``);
* the coupling state ``IS`` (int64: steps done, phase of the current step, samples recorded,
  bit frozen, axial string on, take a sample now) and ``FX`` (float64: the string's top
  torque [N m], the bit's top-speed input [rad/s], its weight input [N], the buoyed weight
  of the string [N]).

A step is resumable: when the bit kernel stops for its buffers (events full, history full) or
an error, the loop returns its status in phase 1; the caller lets the bit's Python driver
finish that advance (``DrillBitModel.advance``: flushing, growing, raising) and resumes in
phase 2.
"""

from __future__ import annotations

import math
from collections import namedtuple

import numpy as np

from ..jit import njit
from ..physics.autodriller import (  # noqa: F401 (the record's layout, re-exported)
    A_GW,
    A_INT,
    A_KI,
    A_KP,
    A_MODE,
    A_ON,
    A_RF,
    A_ROP,
    A_SP,
    A_TF,
    A_V,
    A_VMAX,
    A_VMIN,
    A_WF,
    A_WMAX,
    N_AD,
    ad_step,
)
from ..physics.coupled import P_OMTOP
from ..physics.laws.rgd import AIR, AIRSTICK
from ..physics.mud_motor import M_P, M_TL, M_W, M_WS, motor_step, motor_torque
from ..physics.topdrive import topdrive_step
from . import coupled_kernel as K
from .drillbit_model import SC_TS, SC_W0, SC_WOB, SC_WSC, output_row
from .string_friction import CS_W
from .string_stepper import (
    G_CS,
    I_FRIC,
    I_N,
    N_AB,
    N_S,
    U_OMBOT,
    U_OMTOP,
    U_TBOT,
    advance_to,
    bottom_omega,
    bottom_torque,
    exchange_lines,
    geometry,
    top_torque,
)

TopDriveRec = namedtuple("TopDriveRec", "X Q ctrl")
BitRec = namedtuple("BitRec", "HT HY HFM HFP OUT EV S FS P SC ROW")
# the top drive's parameters Q (topdrive_step's arguments after the state)
Q_SP, Q_J, Q_JC, Q_KP, Q_KI, Q_TMAX, Q_Z, Q_KZT, Q_FHP = range(9)
N_Q = 9
# coupling state IS: steps done in this call, phase of the current step (0: next is the top
# drive; 1: the bit advance is pending; 2: the bit has advanced), samples recorded, bit frozen
# (its integrator stopped unbounded: it no longer advances), axial string on, take a sample
# of the state now before the first step (then cleared), wall friction on in both strings
# (their face speeds exchanged after each step), bit off bottom (no bit: the string's
# bottom is free, its end inertia the lumped BHA, and the bit's columns of the record are
# the string's bottom speed and zeros)
# and a mud motor between the string's bottom and the bit (physics.mud_motor, its record MO:
# the bit's top speed is the rotor's, the string's bottom torque the motor's)
I_K, I_PHASE, I_ROW, I_FROZEN, I_AXIAL, I_SAMPLE, I_WALL, I_OFFB, I_MOTOR = range(9)
N_IS = 9
# coupling state FX: the string's top torque [N m], the bit's top-speed input [rad/s], its
# weight input [N], the buoyed weight of the string [N] (the hook load is it minus the force
# at the top)
F_TAUTOP, F_OMBIT, F_WOB, F_WB = range(4)
N_FX = 4
# the autodriller's record AD: physics.autodriller (A_ON ... A_RF, N_AD)
ST_BAD_WOB = -100  # (no longer returned: the RGD bit lifts off when the string pulls it)
# the bit's outputs used (drillbit_model.OUTPUT_UNITS): omega_bit, torque_string,
# torque_bit, wob, rop, depth, mode
O_OMEGA, O_TSTRING, O_TBIT, O_WOB, O_ROP, O_DEPTH, O_MODE = 0, 1, 2, 3, 5, 6, 12
# the recorded columns (drilling_system.RECORD), and with a motor two more
# (drilling_system.MOTOR_RECORD: its differential pressure [Pa], its speed [rad/s])
N_REC = 13


@njit(inline=True)
def _topdrive(X, Q, ctrl, h, tau_top):
    """One top-drive step with the string torque held (X, Q: the TopDriveRec arrays)."""
    (X[0], X[1], X[2], X[3], X[4], X[5], X[6]) = topdrive_step(
        ctrl, h, tau_top, X[0], X[1], X[2], X[3], X[4], X[5], X[6], Q[Q_SP], Q[Q_J],
        Q[Q_JC], Q[Q_KP], Q[Q_KI], Q[Q_TMAX], Q[Q_Z], Q[Q_KZT], Q[Q_FHP])
    X[7] += h


@njit(inline=True)
def _record(REC, r, X, Ft, It, Fa, Ia, SC, ROW, axial, wb, offb, MO, motor):
    """Sample r of the record REC (one row per column of :data:`.drilling_system.RECORD`)
    from the state now: the top drive's X, the strings (Ft, It), (Fa, Ia), the bit's
    current output row ROW (off bottom: no force on the bit, the hook load the string's
    static weight ``wb``)."""
    REC[0, r] = X[0]  # omega_top
    REC[1, r] = X[5]  # tau_motor
    REC[2, r] = top_torque(Ft, It)
    REC[3, r] = bottom_omega(Ft, It)  # the string's bottom speed with the new bit torque
    REC[4, r] = ROW[O_OMEGA]
    REC[5, r] = ROW[O_TSTRING]
    REC[6, r] = ROW[O_TBIT]
    REC[7, r] = ROW[O_WOB]
    REC[8, r] = ROW[O_ROP]
    REC[9, r] = ROW[O_DEPTH]
    REC[10, r] = ROW[O_MODE]
    if axial:
        REC[11, r] = bottom_torque(Fa, Ia)
        REC[12, r] = wb - top_torque(Fa, Ia)  # physics.string.hook_load
    elif offb:  # off bottom: the hook holds it all
        REC[11, r] = 0.0
        REC[12, r] = wb
    else:
        REC[11, r] = SC[SC_W0]
        REC[12, r] = math.nan
    if motor:
        REC[13, r] = MO[M_P]
        REC[14, r] = MO[M_W] - MO[M_WS]  # (the stator speed of the last step)


@njit(inline=True)
def _off_bottom_row(ROW, Ft, It):  # noqa: E741
    """The bit's output row off bottom: its speed is the string's bottom speed, no torque,
    weight or penetration (depth kept); mode "off-bottom", or "stuck off bottom" while the
    end (the lumped BHA) stands still or the wall friction holds the lowest face."""
    ROW[O_OMEGA] = bottom_omega(Ft, It)
    ROW[O_TSTRING] = 0.0
    ROW[O_TBIT] = 0.0
    ROW[O_WOB] = 0.0
    ROW[O_ROP] = 0.0
    n = It[I_N]  # stuck when the wall friction holds the lowest face (face n - 1)
    stuck = ROW[O_OMEGA] == 0.0 or (It[I_FRIC] != 0 and n > 1
                                     and Ft[geometry(It)[G_CS] + CS_W * n + n - 1] == 0.0)
    ROW[O_MODE] = AIRSTICK if stuck else AIR


@njit(inline=True)
def _bit_row(offb, ROW, Ft, It, HT, HY, FS, S, EV, P, SC):  # noqa: E741
    """The bit's output row now (off bottom: :func:`_off_bottom_row`)."""
    if offb:
        _off_bottom_row(ROW, Ft, It)
    else:
        output_row(HT, HY, FS, S, EV, P, SC, ROW, np.int64(0))  # (a literal: a second compile)


@njit  # (not inlined: a small function of its own, compiled once)
def _autodriller(AD, h, wob, rop, Fa, Ia):  # noqa: E741
    """The block speed of this step from the last step's weight and ROP (low-passed), into
    the axial string's top (hook velocity held over the step)."""
    Fa[Ia[I_N] * N_AB + N_S + U_OMTOP] = ad_step(AD, h, wob, rop)


@njit(inline=True)
def _strings(X, Q, ctrl, h, t1, Ft, It, Fa, Ia, FX, P, ts, axial, wall):  # noqa: E741
    """Phase 0 up to the bit: the top drive with the string's top torque of the last step,
    the torsional string with the new top speed, the bit's top speed from its bottom, the
    axial string with the bit's last axial velocity, the face speeds of the wall friction
    exchanged."""
    _topdrive(X, Q, ctrl, h, FX[F_TAUTOP])
    Ft[It[I_N] * N_AB + N_S + U_OMTOP] = X[0]
    advance_to(Ft, It, t1)
    FX[F_OMBIT] = bottom_omega(Ft, It)
    P[P_OMTOP] = FX[F_OMBIT] * ts
    if axial:
        advance_to(Fa, Ia, t1)
        if wall:
            exchange_lines(Ft, It, Fa, Ia)


@njit(inline=True)
def _motor(motor, MO, FX, P, ts):
    """With a motor, its step: the stator turns with the string's bottom (FX[F_OMBIT] now),
    the bit's torque of the last step is its load; the rotor's speed is the bit's top
    speed."""
    if motor:
        motor_step(MO, FX[F_OMBIT], MO[M_TL])
        FX[F_OMBIT] = MO[M_W]
        P[P_OMTOP] = FX[F_OMBIT] * ts


@njit(inline=True)
def _bottom_torque(motor, MO, ROW):
    """The torque on the string's bottom: the bit's (ROW), or with a motor the motor's
    reactive torque (the bit's torque becomes the rotor's load of the next step)."""
    if motor:
        MO[M_TL] = ROW[O_TSTRING]
        return motor_torque(MO)
    return ROW[O_TSTRING]


@njit(inline=True)
def _weight(FX, Fa, Ia, HT, HY, HFP, S, FS, P, SC):  # noqa: E741
    """The axial string's force on the bit as the bit's weight (< 0: the string pulls the bit
    up; the RGD bit leaves the rock: its lift-off events)."""
    FX[F_WOB] = bottom_torque(Fa, Ia)
    K.set_weight((FX[F_WOB] - SC[SC_W0]) / SC[SC_WSC], HT, HY, HFP, S, FS, P)
    SC[SC_WOB] = FX[F_WOB]
    return K.ST_DONE


def _make(key: str):
    """The compiled loop, its disk cache keyed by ``key``
    (a closure variable: numba's cache key hashes the closure's values but not the sources
    of the functions they call, so without it an edit of the bit kernel, the stepper or the
    physics would leave a stale loop cached)."""

    def system_steps(nsteps, k0, h, every, td, tor, ax, bit, IS, FX, REC, TT, AD, MO):
        """Communication steps IS[I_K] + 1 .. ``nsteps`` of a call that started after step
        ``k0`` (time (k0 + k) h), each the Gauss-Seidel step of the module docstring from
        phase IS[I_PHASE] on; a sample (a column of REC, an entry of TT) every ``every``
        steps (IS[I_ROW] next), and first one of the state now if IS[I_SAMPLE] is set.
        Returns ``ST_DONE`` at the end, :data:`ST_BAD_WOB`, or the bit kernel's status when
        its advance stops (phase 1 kept: the caller finishes it, sets phase 2, calls again).
        MO: the motor's record (used when IS[I_MOTOR] is set).
        The records are unpacked once here: numba counts references per array each time a
        record is passed on."""
        if len(key) == 0:  # the cache key (see _make); never true
            return -1
        X, Q, ctrl = td
        Ft, It = tor
        Fa, Ia = ax
        HT, HY, HFM, HFP, OUT, EV, S, FS, P, SC, ROW = bit
        ts = SC[SC_TS]
        axial = IS[I_AXIAL] != 0
        wall = IS[I_WALL] != 0 and axial
        offb = IS[I_OFFB] != 0
        motor = IS[I_MOTOR] != 0
        if IS[I_SAMPLE] != 0:  # a sample of the state now first: the bit's outputs now
            _bit_row(offb, ROW, Ft, It, HT, HY, FS, S, EV, P, SC)
        sample = IS[I_SAMPLE] != 0
        t_sample = k0 * h
        status = K.ST_DONE
        k = IS[I_K]
        while True:
            if sample:  # the bit's output row is current (phase 2 evaluates it)
                r = IS[I_ROW]
                _record(REC, r, X, Ft, It, Fa, Ia, SC, ROW, axial, FX[F_WB], offb, MO,
                        motor)
                TT[r] = t_sample
                IS[I_ROW] = r + 1
                IS[I_SAMPLE] = 0
            if k >= nsteps:
                break
            t1 = (k0 + k + 1) * h
            if IS[I_PHASE] == 0:
                # the top drive with the string's top torque of the last step, the strings,
                # the bit's top speed and weight from the string's bottom
                if AD[A_ON] != 0.0 and axial:
                    _autodriller(AD, h, FX[F_WOB], AD[A_ROP], Fa, Ia)
                _strings(X, Q, ctrl, h, t1, Ft, It, Fa, Ia, FX, P, ts, axial, wall)
                _motor(motor, MO, FX, P, ts)
                if axial and not offb:
                    status = _weight(FX, Fa, Ia, HT, HY, HFP, S, FS, P, SC)
                    if status != K.ST_DONE:
                        break
                IS[I_PHASE] = 2 if offb else 1  # off bottom: no bit to advance
            if IS[I_PHASE] == 1:
                if IS[I_FROZEN] == 0:
                    status = K.advance(t1 / ts, HT, HY, HFM, HFP, OUT, EV, S, FS, P)
                    if status != K.ST_DONE:
                        break
                IS[I_PHASE] = 2
            # phase 2: the bit's torque and axial velocity into the strings, the string's new
            # top torque for the next step
            _bit_row(offb, ROW, Ft, It, HT, HY, FS, S, EV, P, SC)
            AD[A_ROP] = ROW[O_ROP]
            Ft[It[I_N] * N_AB + N_S + U_TBOT] = _bottom_torque(motor, MO, ROW)
            if axial:
                Fa[Ia[I_N] * N_AB + N_S + U_OMBOT] = ROW[O_ROP]
            FX[F_TAUTOP] = top_torque(Ft, It)
            IS[I_PHASE] = 0
            k += 1
            IS[I_K] = k
            sample = k % every == 0
            t_sample = t1
        return status

    return njit(system_steps, nrt=False)


_KERNELS: list = []


def kernel():
    """``system_steps``, compiled on first use (its cache key hashes the kernel sources,
    :func:`.coupled_aot.source_key`)."""
    if not _KERNELS:
        from .coupled_aot import source_key

        _KERNELS.append(_make(source_key()))
    return _KERNELS[0]


__all__ = ["TopDriveRec", "BitRec", "kernel", "ST_BAD_WOB", "I_K", "I_PHASE", "I_ROW",
           "I_FROZEN", "I_AXIAL", "I_SAMPLE", "I_WALL", "I_OFFB", "I_MOTOR", "N_IS", "F_TAUTOP",
           "F_OMBIT", "F_WOB", "F_WB", "N_AD", "A_ON", "A_MODE", "A_INT", "A_SP",
           "A_KP", "A_KI", "A_VMIN", "A_VMAX", "A_WMAX", "A_GW", "A_V", "A_ROP", "A_TF",
           "A_WF", "A_RF",
           "N_FX", "N_Q", "N_REC"]
