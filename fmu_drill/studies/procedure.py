"""A driller's procedure: a sequence of steps with set-points, run in process (issue 16 item
5, part; docs/string.md "Procedures").

A procedure is a TOML file of ``[[step]]`` tables, each with a ``duration`` [s] and set-points
that hold from its start (``rpm`` ramps linearly over the step from the value before it):

    [procedure]
    bottom = "off"          # "off": the bit off bottom for the whole procedure; "on": drilling
    [[step]]
    name = "ramp up"
    duration = 20.0
    rpm = 60.0              # surface speed set-point [rpm], ramped over the step
    [[step]]
    duration = 30.0         # hold

On bottom the weight or the rate of penetration is the autodriller's set-point: ``wob`` [N]
or ``rop`` [m/h] (one of them per step; ``wob_max`` [N] limits the weight in ROP mode), held
from the step's start. The bit stays on or off bottom for the whole procedure: lifting it off
and tagging bottom again need the bit's lift-off, which the bit model does not have yet (a
procedure that changes ``bottom`` is refused naming the step). Every key is checked before any
work: one line naming the step, the key and the allowed range.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import FileFormatError, ParameterError, reading
from ..numerics.drilling_kernel import (
    A_GW,
    A_INT,
    A_KI,
    A_KP,
    A_MODE,
    A_RF,
    A_SP,
    A_V,
    A_WF,
    A_WMAX,
    Q_SP,
)
from ..numerics.drilling_system import RECORD, DrillingSystem, SystemResult
from ..physics.autodriller import DEFAULT_GAINS, MODES, AutodrillerParams

STEP_KEYS = {"name": None, "duration": (0.0, 1e4, "s"), "rpm": (0.0, 400.0, "rpm"),
             "wob": (0.0, 1e7, "N"), "rop": (0.0, 360.0, "m/h"), "wob_max": (0.0, 1e7, "N")}
CHUNK = 0.01  # s: the set-points are updated every CHUNK (a ramp is a staircase of CHUNK)
MAX_DURATION = 1e4  # s in total


@dataclass(frozen=True)
class Step:
    name: str
    duration: float
    rpm: float | None = None
    wob: float | None = None
    rop: float | None = None  # m/h
    wob_max: float | None = None


@dataclass(frozen=True)
class Procedure:
    bottom: str
    steps: tuple = field(default_factory=tuple)

    @property
    def duration(self) -> float:
        return sum(s.duration for s in self.steps)

    @property
    def drilling(self) -> bool:
        return self.bottom == "on"


def _step(i: int, raw: dict) -> Step:
    where = f"step {i + 1}" + (f" ({raw['name']})" if isinstance(raw.get("name"), str) else "")
    bad = sorted(set(raw) - set(STEP_KEYS))
    if bad:
        raise ParameterError(f"procedure {where}", bad[0], "a set-point among "
                             + ", ".join(k for k in STEP_KEYS if k != "name"))
    if "duration" not in raw:
        raise ParameterError(f"procedure {where} duration", "missing", "a time in (0, 1e4] s")
    vals = {}
    for k, rng in STEP_KEYS.items():
        if k == "name" or k not in raw:
            continue
        lo, hi, unit = rng
        v = raw[k]
        if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v) \
                or not (lo < v <= hi or (k == "rpm" and v == 0.0)):
            allowed = f"in [0, {hi:g}] {unit}" if k == "rpm" else f"in (0, {hi:g}] {unit}"
            raise ParameterError(f"procedure {where} {k}", v, allowed)
        vals[k] = float(v)
    if "wob" in vals and "rop" in vals:
        raise ParameterError(f"procedure {where}", "wob and rop", "one autodriller set-point "
                             "per step")
    if "wob_max" in vals and "rop" not in vals:
        raise ParameterError(f"procedure {where} wob_max", vals["wob_max"],
                             "given with rop (the weight limit of the ROP mode)")
    return Step(str(raw.get("name", f"step {i + 1}")), **vals)


def load_procedure(path: str | Path) -> Procedure:
    """Read and check a procedure file (module doc); ParameterError or FileFormatError name
    the step and the key."""
    path = Path(path)
    with reading(path, "a procedure .toml file"):
        with open(path, "rb") as f:
            data = tomllib.load(f)
    head = data.get("procedure", {})
    unknown = sorted(set(data) - {"procedure", "step"}) + sorted(set(head) - {"bottom"})
    if unknown:
        raise ParameterError("procedure", unknown[0], "tables [procedure] (key bottom) and "
                             "[[step]]")
    bottom = head.get("bottom", "off")
    if bottom not in ("on", "off"):
        raise ParameterError("procedure bottom", bottom, "'on' (drilling) or 'off' (the bit "
                             "off bottom), the same for every step")
    raw = data.get("step", [])
    if not isinstance(raw, list) or not raw:
        raise FileFormatError(str(path), "no [[step]] table", "a procedure .toml file")
    steps = tuple(_step(i, s) for i, s in enumerate(raw))
    for i, s in enumerate(steps):
        if bottom == "off" and (s.wob is not None or s.rop is not None):
            raise ParameterError(f"procedure step {i + 1} ({s.name})", "wob" if s.wob else "rop",
                                 "no weight or ROP set-point off bottom (bottom = 'off'; "
                                 "lifting off and tagging bottom are not in the model yet)")
    if bottom == "on" and steps[0].rpm is None:
        raise ParameterError("procedure step 1 rpm", "missing", "the drilling speed in (0, 400] "
                             "rpm (on bottom the procedure starts from steady drilling)")
    if bottom == "on" and any(s.rpm == 0.0 for s in steps):
        raise ParameterError("procedure rpm", 0.0, "> 0 rpm on bottom (stopping the rotation "
                             "on bottom needs lift-off, not in the model yet)")
    if sum(s.duration for s in steps) > MAX_DURATION:
        raise ParameterError("procedure duration", sum(s.duration for s in steps),
                             f"<= {MAX_DURATION:g} s in total (the record, a sample every "
                             f"{CHUNK:g} s, stays within about 100 MB)")
    return Procedure(bottom, steps)


def _autodriller(proc: Procedure) -> AutodrillerParams | None:
    first = next((s for s in proc.steps if s.wob is not None or s.rop is not None), None)
    if first is None:
        return None
    if first.wob is not None:
        return AutodrillerParams("wob", first.wob)
    return AutodrillerParams("rop", first.rop / 3600.0, wob_max=first.wob_max or 1e6)


def _set_autodriller(sys_: DrillingSystem, s: Step) -> None:
    """A step's WOB or ROP set-point into the running autodriller (bumpless on a mode change:
    the integrator re-set so that the block speed is kept)."""
    ad = sys_._ad
    mode = "wob" if s.wob is not None else "rop"
    ad[A_SP] = s.wob if s.wob is not None else s.rop / 3600.0
    if mode == "rop":
        ad[A_WMAX] = s.wob_max or 1e6
    if MODES[int(ad[A_MODE])] != mode:
        kp, ki = DEFAULT_GAINS[mode]
        ad[A_MODE], ad[A_KP], ad[A_KI] = MODES.index(mode), kp, ki
        # the new law's error from the filtered measurements, its integrator set so that its
        # first output is the block speed now (autodriller_step's errors)
        e = (ad[A_SP] - ad[A_WF] if mode == "wob"
             else min(ad[A_SP] - ad[A_RF], ad[A_GW] * (ad[A_WMAX] - ad[A_WF])))
        ad[A_INT] = (ad[A_V] - kp * e) / ki


def run_procedure(preset, proc: Procedure, controller: str = "softspeed",
                  step: float = 1e-3, progress=None) -> tuple[SystemResult, list]:
    """Run ``proc`` on ``preset`` in process; (the record of the whole procedure, sampled
    every CHUNK, and the steps' start times)."""
    rpm0 = proc.steps[0].rpm if proc.drilling else 0.0
    first_rpm = next((s.rpm for s in proc.steps if s.rpm), 60.0)
    sys_ = DrillingSystem.from_preset(
        preset, controller=controller, rpm=rpm0 if proc.drilling else first_rpm, step=step,
        off_bottom=not proc.drilling, start="steady" if proc.drilling else "rest",
        autodriller=_autodriller(proc) if proc.drilling else None)
    every = max(1, int(round(CHUNK / step)))
    chunk = every * step
    rpm_now = rpm0
    parts, starts, t = [], [], 0.0
    sys_._tdq[Q_SP] = rpm_now * math.pi / 30.0
    for s in proc.steps:
        starts.append(t)
        if s.wob is not None or s.rop is not None:
            _set_autodriller(sys_, s)
        target = rpm_now if s.rpm is None else s.rpm
        n = max(1, int(round(s.duration / chunk)))
        for k in range(n):
            r = rpm_now + (target - rpm_now) * (k + 1) / n  # the set-point at the chunk's end
            sys_._tdq[Q_SP] = r * math.pi / 30.0
            res = sys_.run(sys_.t + chunk, record_every=every)
            parts.append(res)
            if progress is not None:
                progress(sys_.t, proc.duration)
        rpm_now = target
        t = sys_.t
    data = {c: np.concatenate([parts[0][c][:1]] + [p[c][1:] for p in parts]) for c in RECORD}
    tt = np.concatenate([parts[0].t[:1]] + [p.t[1:] for p in parts])
    return SystemResult(tt, data, chunk, sum(p.steps for p in parts),
                        sum(p.wall_time for p in parts)), starts


__all__ = ["Procedure", "Step", "load_procedure", "run_procedure", "STEP_KEYS"]
