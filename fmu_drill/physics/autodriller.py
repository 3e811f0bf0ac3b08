"""Autodriller: the block (hook) released to hold a weight-on-bit or a rate-of-penetration
set-point (issue 16 item 4; docs/string.md "Autodriller").

The driller's autodriller lowers the block at a speed v_b [m/s] (down > 0) chosen by a PI law
on the error of the controlled quantity, with the usual limits:

* ``mode = "wob"``: e = WOB_sp - WOB [N] (the weight on bit measured, here the force of the
  string's lowest cell on the bit); v_b = Kp e + Ki int e;
* ``mode = "rop"``: e = min(ROP_sp - ROP, g (wob_max - WOB)) [m/s] (the bit's rate of
  penetration, and the weight limit as a speed through the gain g = ``wob_gain`` [(m/s)/N],
  about the bit's drilling response): the lower of the two errors drives one PI, so the weight
  limit takes over as the weight nears wob_max, without a second integrator to wind up;
* both measurements pass a first-order low-pass filter of time constant ``filter_time``
  (2 s by default: the weight on bit oscillates at the string's axial modes, and drillers
  read it from a filtered hook load);
* v_b is clamped to [v_min, v_max] (v_min = 0 by default: the autodriller never hoists), with
  the integrator frozen while clamped (anti-windup).

Discretisation: explicit, one step of length h with the measurements of the last step (the
block speed is held over the step, like every other input of the Gauss-Seidel coupling).
The law is an njit function of scalars (:func:`autodriller_step`): the in-process fused loop
calls it (numerics/drilling_kernel.py). SI units.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ..errors import ParameterError, check_finite
from ..jit import njit

MODES = ("wob", "rop")
AD_WOB, AD_ROP = range(2)
# (kp, ki) per mode, from the loop the block closes: the string's axial stiffness K = E A / L
# (2.4e5 N/m for 3 km of 5 in pipe) turns the block speed into weight, dWOB/dt = K (v - ROP),
# and the bit's drilling response g = dROP/dWOB (about 4e-7 (m/s)/N on the field bit at
# 60 rpm) turns weight into ROP. WOB mode: s^2 + K (kp + g) s + K ki = 0 gives with kp = 2e-7
# (m/s)/N and ki = 5e-8 (m/s)/(N s) the poles -0.07 +- 0.09 i 1/s (about 14 s, slow against
# the weight's oscillation at the axial modes, 2-3 Hz, and the 2 s filter); ROP mode:
# s^2 + K g (1 + kp) s + K g ki = 0 with kp = 1, ki = 0.1 1/s: a double pole near -0.1 1/s
DEFAULT_GAINS = {"wob": (2e-7, 5e-8), "rop": (1.0, 0.1)}


@dataclass(frozen=True)
class AutodrillerParams:
    """Autodriller settings (SI): mode "wob" or "rop"; setpoint [N] or [m/s]; kp [(m/s)/N] or
    [1], ki [(m/s)/(N s)] or [1/s] of the chosen mode (default :data:`DEFAULT_GAINS`); v_max,
    v_min [m/s] block speed limits (down > 0); wob_max [N] the weight limit of the "rop" mode
    and wob_gain [(m/s)/N] its error as a speed; filter_time [s] of the measurements."""

    mode: str = "wob"
    setpoint: float = 45e3
    kp: float | None = None  # default: DEFAULT_GAINS of the mode
    ki: float | None = None
    v_max: float = 0.05
    v_min: float = 0.0
    wob_max: float = 1e6
    wob_gain: float = 2e-7  # (m/s)/N: the weight limit's error as a speed ("rop" mode)
    filter_time: float = 2.0  # s, first-order low-pass of both measurements

    def __post_init__(self):
        if self.mode not in MODES:
            raise ParameterError("autodriller mode", self.mode, "'wob' or 'rop'")
        kp, ki = DEFAULT_GAINS[self.mode]
        if self.kp is None:
            object.__setattr__(self, "kp", kp)
        if self.ki is None:
            object.__setattr__(self, "ki", ki)
        sp = check_finite("autodriller setpoint", self.setpoint)
        if self.mode == "wob" and not 0.0 < sp <= 1e7:
            raise ParameterError("autodriller setpoint", sp, "a weight on bit in (0, 1e7] N")
        if self.mode == "rop" and not 0.0 < sp <= 0.1:
            raise ParameterError("autodriller setpoint", sp, "a rate of penetration in "
                                 "(0, 0.1] m/s (360 m/h)")
        for name in ("kp", "ki", "wob_gain"):
            v = check_finite(f"autodriller {name}", getattr(self, name))
            if not 0.0 <= v <= 1e3:
                raise ParameterError(f"autodriller {name}", v, "in [0, 1000]")
        vmax = check_finite("autodriller v_max", self.v_max)
        vmin = check_finite("autodriller v_min", self.v_min)
        if not -1.0 <= vmin < vmax <= 1.0:
            raise ParameterError("autodriller v_min, v_max", (vmin, vmax),
                                 "-1 <= v_min < v_max <= 1 m/s")
        if not 0.0 < check_finite("autodriller wob_max", self.wob_max) <= 1e7:
            raise ParameterError("autodriller wob_max", self.wob_max, "in (0, 1e7] N")
        if not 0.0 <= check_finite("autodriller filter_time", self.filter_time) <= 1e3:
            raise ParameterError("autodriller filter_time", self.filter_time,
                                 "in [0, 1000] s (0: no filter)")

    @property
    def code(self) -> int:
        return MODES.index(self.mode)


@njit(inline=True)
def _pi(e, integ, kp, ki, h, v_min, v_max):
    """A clamped PI output and its integrator (frozen while the output is clamped)."""
    v = kp * e + ki * (integ + e * h)
    if v > v_max:
        return v_max, integ
    if v < v_min:
        return v_min, integ
    return v, integ + e * h


@njit
def autodriller_step(mode, h, wob, rop, integ, setpoint, kp, ki, v_min, v_max, wob_max, gw):
    """One step of length h [s]: (block speed [m/s], integrator) from the (filtered) ``wob``
    [N] and ``rop`` [m/s] of the last step; "rop" mode: the lower of the ROP error and the
    weight limit's error gw (wob_max - wob)."""
    if mode == AD_WOB:
        e = setpoint - wob
    else:
        e = min(setpoint - rop, gw * (wob_max - wob))
    return _pi(e, integ, kp, ki, h, v_min, v_max)


@njit(inline=True)
def low_pass(y, x, h, tf):
    """One step of a first-order low-pass of time constant tf [s] (exact for x held)."""
    if tf <= 0.0:
        return x
    return x + (y - x) * math.exp(-h / tf)


# -- the autodriller's record AD (float64), shared by the in-process coupling
# (numerics/drilling_kernel.py) and the TopDrive FMU's axial channel: on (0: the block held
# by hand at A_V), mode, integrator, set-point, kp, ki, v_min, v_max, wob_max, the weight
# limit's gain [(m/s)/N], the block speed now [m/s], the bit's ROP at the end of the last step
# [m/s] (in process: the measurement of the next step), the filter's time constant [s], the
# filtered weight [N] and ROP [m/s]
(A_ON, A_MODE, A_INT, A_SP, A_KP, A_KI, A_VMIN, A_VMAX, A_WMAX, A_GW, A_V, A_ROP, A_TF,
 A_WF, A_RF) = range(15)
N_AD = 15


@njit  # (not inlined: a small function of its own, compiled once)
def ad_step(AD, h, wob, rop):
    """The block speed [m/s] of this step from the last step's weight [N] and ROP [m/s]
    (low-passed): the autodriller's law on its record AD, which it updates."""
    AD[A_WF] = low_pass(AD[A_WF], wob, h, AD[A_TF])
    AD[A_RF] = low_pass(AD[A_RF], rop, h, AD[A_TF])
    v, AD[A_INT] = autodriller_step(
        int(AD[A_MODE]), h, AD[A_WF], AD[A_RF], AD[A_INT], AD[A_SP], AD[A_KP], AD[A_KI],
        AD[A_VMIN], AD[A_VMAX], AD[A_WMAX], AD[A_GW])
    AD[A_V] = v
    return v


def _mode_error(AD) -> float:
    """The error of AD's mode from its filtered measurements (autodriller_step's)."""
    if int(AD[A_MODE]) == AD_WOB:
        return AD[A_SP] - AD[A_WF]
    return min(AD[A_SP] - AD[A_RF], AD[A_GW] * (AD[A_WMAX] - AD[A_WF]))


def ad_start(AD, params: AutodrillerParams, v0: float, wob0: float, rop0: float) -> None:
    """AD of an autodriller with ``params`` taking over a block moving at ``v0`` [m/s], the
    weight ``wob0`` [N] and the ROP ``rop0`` [m/s] now (bumpless: its first block speed is
    v0)."""
    AD[:] = 0.0
    AD[[A_ON, A_MODE, A_SP, A_KP, A_KI, A_VMIN, A_VMAX, A_WMAX, A_GW, A_TF]] = (
        1.0, params.code, params.setpoint, params.kp, params.ki, params.v_min, params.v_max,
        params.wob_max, params.wob_gain, params.filter_time)
    AD[[A_V, A_ROP, A_WF, A_RF]] = (v0, rop0, wob0, rop0)
    AD[A_INT] = (v0 - params.kp * _mode_error(AD)) / params.ki if params.ki > 0 else 0.0


def ad_hold(AD, v: float) -> None:
    """The block held by hand at ``v`` [m/s] (down > 0) from the next step: the autodriller
    released."""
    AD[A_ON] = 0.0
    AD[A_V] = v


def ad_engage(AD, mode: str, setpoint: float, wob_max: float | None, wob_now: float,
              rop_now: float, gains: tuple[float, float] | None = None) -> None:
    """The autodriller holds ``setpoint`` (mode "wob" [N] or "rop" [m/s]; ``wob_max`` [N] the
    weight limit of the ROP mode, None: kept) from the next step, bumplessly: on a change of
    mode, or after the block was held by hand (then its filters restart at the measurements
    ``wob_now`` [N], ``rop_now`` [m/s]), its integrator is set so that its first block speed
    is the one now; ``gains`` (kp, ki) of the new mode (default :data:`DEFAULT_GAINS`)."""
    AD[A_SP] = setpoint
    if mode == "rop" and wob_max is not None:
        AD[A_WMAX] = wob_max
    if AD[A_ON] != 0.0 and MODES[int(AD[A_MODE])] == mode:
        return
    if AD[A_ON] == 0.0:  # held by hand until now: the filters restart here
        AD[A_WF] = wob_now
        AD[A_RF] = rop_now
    kp, ki = DEFAULT_GAINS[mode] if gains is None else gains
    AD[A_ON], AD[A_MODE], AD[A_KP], AD[A_KI] = 1.0, MODES.index(mode), kp, ki
    AD[A_INT] = (AD[A_V] - kp * _mode_error(AD)) / ki if ki > 0 else 0.0


__all__ = ["AutodrillerParams", "autodriller_step", "low_pass", "MODES", "AD_WOB", "AD_ROP",
           "DEFAULT_GAINS", "ad_step", "ad_start", "ad_hold", "ad_engage", "N_AD", "A_ON",
           "A_MODE", "A_INT", "A_SP", "A_KP", "A_KI", "A_VMIN", "A_VMAX", "A_WMAX", "A_GW",
           "A_V", "A_ROP", "A_TF", "A_WF", "A_RF"]
