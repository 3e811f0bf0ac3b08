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

On bottom (``bottom = "on"``: the procedure starts from steady drilling) each step may set
the autodriller's set-point, ``wob`` [N] or ``rop`` [m/h] (one of them per step; ``wob_max``
[N] limits the weight in ROP mode), or take the block by hand: ``block_speed`` [m/h], down > 0
(lowering, tagging bottom), < 0 picking up (the string pulls the bit and the bit lifts off the
rock, then hangs from it). The set-point or the block speed holds until a step changes it;
until the first one, the autodriller holds the steady weight. ``rpm = 0`` stops the rotation
(on bottom the bit sticks in its cut). Off bottom (``bottom = "off"``, the hook holding the
string, the bit never on the rock) only ``rpm`` is set. Every key is checked before any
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
    Q_SP,
)
from ..numerics.drilling_system import RECORD, DrillingSystem, SystemResult
from ..physics.autodriller import AutodrillerParams

STEP_KEYS = {"name": None, "duration": (0.0, 1e4, "s"), "rpm": (0.0, 400.0, "rpm"),
             "wob": (0.0, 1e7, "N"), "rop": (0.0, 360.0, "m/h"), "wob_max": (0.0, 1e7, "N"),
             "block_speed": (-3600.0, 3600.0, "m/h")}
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
    block_speed: float | None = None  # m/h, down > 0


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
        closed = k in ("rpm", "block_speed")  # (0 allowed: stop rotating, hold the block)
        if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v) \
                or not (lo < v <= hi or (closed and lo <= v <= hi)):
            allowed = (f"in [{lo:g}, {hi:g}] {unit}" if closed
                       else f"in (0, {hi:g}] {unit}")
            if k == "block_speed":
                allowed += " (down > 0, < 0 picks up)"
            raise ParameterError(f"procedure {where} {k}", v, allowed)
        vals[k] = float(v)
    given = [k for k in ("wob", "rop", "block_speed") if k in vals]
    if len(given) > 1:
        raise ParameterError(f"procedure {where}", " and ".join(given), "one of wob, rop "
                             "(the autodriller's set-point) and block_speed (the block by "
                             "hand) per step")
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
        key = next((k for k in ("wob", "rop", "block_speed") if getattr(s, k) is not None),
                   None)
        if bottom == "off" and key is not None:
            raise ParameterError(f"procedure step {i + 1} ({s.name})", key,
                                 "no weight, ROP or block speed with bottom = 'off' (the "
                                 "hook holds the string still; with bottom = 'on' a negative "
                                 "block_speed picks the bit up off bottom)")
    if bottom == "on" and not steps[0].rpm:
        raise ParameterError("procedure step 1 rpm", steps[0].rpm or "missing",
                             "the drilling speed in (0, 400] rpm (on bottom the procedure "
                             "starts from steady drilling)")
    if sum(s.duration for s in steps) > MAX_DURATION:
        raise ParameterError("procedure duration", sum(s.duration for s in steps),
                             f"<= {MAX_DURATION:g} s in total (the record, a sample every "
                             f"{CHUNK:g} s, stays within about 100 MB)")
    return Procedure(bottom, steps)


def _autodriller(proc: Procedure, wob0: float) -> AutodrillerParams:
    """The autodriller of an on-bottom procedure: the first step's set-point, else holding
    the steady weight ``wob0`` [N] until a step sets one."""
    first = proc.steps[0]
    if first.rop is not None:
        return AutodrillerParams("rop", first.rop / 3600.0, wob_max=first.wob_max or 1e6)
    return AutodrillerParams("wob", wob0 if first.wob is None else first.wob)


def _apply(sys_: DrillingSystem, s: Step) -> None:
    """A step's axial set-point: the autodriller's (bumpless on a change of mode or after the
    block was held by hand) or the block speed by hand."""
    if s.block_speed is not None:
        sys_.hold_block_velocity(s.block_speed / 3600.0)
    elif s.wob is not None:
        sys_.engage_autodriller("wob", s.wob)
    elif s.rop is not None:
        sys_.engage_autodriller("rop", s.rop / 3600.0, s.wob_max)


def run_procedure(preset, proc: Procedure, controller: str = "softspeed",
                  step: float = 1e-3, progress=None) -> tuple[SystemResult, list]:
    """Run ``proc`` on ``preset`` in process; (the record of the whole procedure, sampled
    every CHUNK, and the steps' start times)."""
    rpm0 = proc.steps[0].rpm if proc.drilling else 0.0
    first_rpm = next((s.rpm for s in proc.steps if s.rpm), 60.0)
    kw = {}
    if proc.drilling:
        from ..numerics.drilling_system import preset_system

        kw["autodriller"] = _autodriller(proc, preset_system(preset, controller, rpm0)[2].W0)
    sys_ = DrillingSystem.from_preset(
        preset, controller=controller, rpm=rpm0 if proc.drilling else first_rpm, step=step,
        off_bottom=not proc.drilling, start="steady" if proc.drilling else "rest", **kw)
    every = max(1, int(round(CHUNK / step)))
    chunk = every * step
    rpm_now = rpm0
    parts, starts, t = [], [], 0.0
    block = [sys_.block_velocity or 0.0]  # the block speed [m/s] at each sample
    sys_._tdq[Q_SP] = rpm_now * math.pi / 30.0
    for s in proc.steps:
        starts.append(t)
        if proc.drilling:
            _apply(sys_, s)
        target = rpm_now if s.rpm is None else s.rpm
        n = max(1, int(round(s.duration / chunk)))
        for k in range(n):
            r = rpm_now + (target - rpm_now) * (k + 1) / n  # the set-point at the chunk's end
            sys_._tdq[Q_SP] = r * math.pi / 30.0
            res = sys_.run(sys_.t + chunk, record_every=every)
            parts.append(res)
            block.append(sys_.block_velocity or 0.0)
            if progress is not None:
                progress(sys_.t, proc.duration)
        rpm_now = target
        t = sys_.t
    data = {c: np.concatenate([parts[0][c][:1]] + [p[c][1:] for p in parts]) for c in RECORD}
    data["block_velocity"] = np.array(block)
    tt = np.concatenate([parts[0].t[:1]] + [p.t[1:] for p in parts])
    units = dict(parts[0].units) | {"block_velocity": "m/s"}
    return SystemResult(tt, data, chunk, sum(p.steps for p in parts),
                        sum(p.wall_time for p in parts), units=units), starts


__all__ = ["Procedure", "Step", "load_procedure", "run_procedure", "STEP_KEYS"]
