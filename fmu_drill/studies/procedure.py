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


class _InProcess:
    """The procedure's system in process (:class:`DrillingSystem`)."""

    def __init__(self, preset, proc: Procedure, controller: str, step: float, rpm0: float):
        kw = {}
        if proc.drilling:
            from ..numerics.drilling_system import preset_system

            kw["autodriller"] = _autodriller(proc, preset_system(preset, controller,
                                                                 rpm0)[2].W0)
        first_rpm = next((s.rpm for s in proc.steps if s.rpm), 60.0)
        self.sys = DrillingSystem.from_preset(
            preset, controller=controller, rpm=rpm0 if proc.drilling else first_rpm,
            step=step, off_bottom=not proc.drilling,
            start="steady" if proc.drilling else "rest", motor=None, **kw)  # (no motor)

    def set_rpm(self, rpm: float) -> None:
        self.sys._tdq[Q_SP] = rpm * math.pi / 30.0

    def apply(self, s: Step) -> None:
        _apply(self.sys, s)

    def run(self, t_end: float, every: int) -> SystemResult:
        v0 = self.sys.block_velocity or 0.0
        r = self.sys.run(t_end, record_every=every)
        v = np.full(r.t.size, self.sys.block_velocity or 0.0)  # (sampled at the chunk's end)
        v[0] = v0
        r.data["block_velocity"] = v
        return r

    def block_velocity(self) -> float:
        return self.sys.block_velocity or 0.0

    def get_state(self):
        return self.sys.get_state()

    def set_state(self, st) -> None:
        self.sys.set_state(st)

    def close(self) -> None:
        pass


class _ThroughFmus:
    """The procedure's system through the FMUs: TopDrive (its tunable ``omega_sp`` and axial
    channel: the autodriller or the block by hand), DrillString, DrillBit
    (:mod:`fmu_drill.cosim.string_system`); off bottom TopDrive + DrillString."""

    def __init__(self, preset, proc: Procedure, controller: str, step: float, rpm0: float,
                 fmus=None):
        from ..cosim.string_system import make_string_master, string_starts
        from ..numerics.drilling_system import preset_system

        first_rpm = next((s.rpm for s in proc.steps if s.rpm), 60.0)
        ad = None
        if proc.drilling:
            ad = _autodriller(proc, preset_system(preset, controller, rpm0)[2].W0)
        starts = string_starts(preset, controller, rpm0 if proc.drilling else first_rpm,
                               step=step, off_bottom=not proc.drilling,
                               start="steady" if proc.drilling else "rest", autodriller=ad)
        self.step = step
        self.master = make_string_master(starts, fmus)
        self.td = self.master.fmus["topdrive"]
        self._block = starts["topdrive"].get("block_speed", 0.0)

    def _set(self, kind: str, name: str, value) -> None:
        self.td.call(f"set{kind}", [self.td.vr(name)], [value])

    def set_rpm(self, rpm: float) -> None:
        self._set("Real", "omega_sp", rpm * math.pi / 30.0)

    def apply(self, s: Step) -> None:
        if s.block_speed is not None:
            self._set("Integer", "autodriller", 0)
            self._set("Real", "block_speed", s.block_speed / 3600.0)
        elif s.wob is not None:
            self._set("Real", "ad_wob_setpoint", s.wob)
            self._set("Integer", "autodriller", 1)
        elif s.rop is not None:
            self._set("Real", "ad_rop_setpoint", s.rop / 3600.0)
            self._set("Real", "ad_wob_max", s.wob_max or 1e6)
            self._set("Integer", "autodriller", 2)

    def run(self, t_end: float, every: int) -> SystemResult:
        from ..cosim.string_system import as_system_result

        res = self.master.run(t_end, self.step, record_every=every)
        r = as_system_result(res)
        r.data["block_velocity"] = (np.asarray(res["topdrive.block_velocity"])
                                    if "topdrive.block_velocity" in res.data
                                    else np.zeros(r.t.size))
        self._block = float(r.data["block_velocity"][-1])
        return r

    def block_velocity(self) -> float:
        return self._block

    def get_state(self):
        return self.master.get_states(), self.master.t, self._block

    def set_state(self, st) -> None:
        states, self.master.t, self._block = st
        self.master.set_states(states)

    def close(self) -> None:
        self.master.close()


class ProcedureRun:
    """A procedure on a preset, step by step: in process (``through`` "process") or through
    the FMUs ("fmus", the FMUs of ``fmus`` or the built ones): the same set-points at the same
    instants. :meth:`run_step` runs step i (its set-points, the rpm ramp as a staircase of
    CHUNK), :meth:`result` joins the record (a sample every CHUNK, with ``block_velocity``),
    ``get_state``/``set_state`` roll the whole system back (FMUs: fmi2Get/SetFMUstate)."""

    def __init__(self, preset, proc: Procedure, controller: str = "softspeed",
                 step: float = 1e-3, through: str = "process", fmus=None):
        if through not in ("process", "fmus"):
            raise ParameterError("through", through, "'process' or 'fmus'")
        self.proc = proc
        self.rpm0 = proc.steps[0].rpm if proc.drilling else 0.0
        self.sys = (_InProcess(preset, proc, controller, step, self.rpm0) if through == "process"
                    else _ThroughFmus(preset, proc, controller, step, self.rpm0, fmus))
        self.every = max(1, int(round(CHUNK / step)))
        self.chunk = self.every * step
        self.step = step
        self.rpm_now = self.rpm0
        self.t = 0.0
        self.parts: list = []
        self.starts: list = []
        self.sys.set_rpm(self.rpm0)

    def run_step(self, i: int, progress=None) -> None:
        s = self.proc.steps[i]
        self.starts.append(self.t)
        if self.proc.drilling:
            self.sys.apply(s)
        target = self.rpm_now if s.rpm is None else s.rpm
        n = max(1, int(round(s.duration / self.chunk)))
        k0 = int(round(self.t / self.step))
        for k in range(n):
            r = self.rpm_now + (target - self.rpm_now) * (k + 1) / n  # at the chunk's end
            self.sys.set_rpm(r)
            kk = k0 + (k + 1) * self.every  # (an integer grid: no accumulated round-off)
            self.parts.append(self.sys.run(kk * self.step, self.every))
            if progress is not None:
                progress(kk * self.step, self.proc.duration)
        self.rpm_now = target
        self.t = (k0 + n * self.every) * self.step

    def run(self, progress=None) -> tuple[SystemResult, list]:
        try:
            for i in range(len(self.proc.steps)):
                self.run_step(i, progress)
        finally:
            self.sys.close()
        return self.result(), self.starts

    def result(self) -> SystemResult:
        parts = self.parts
        cols = list(RECORD) + ["block_velocity"]
        data = {c: np.concatenate([parts[0][c][:1]] + [p[c][1:] for p in parts]) for c in cols}
        tt = np.concatenate([parts[0].t[:1]] + [p.t[1:] for p in parts])
        units = dict(parts[0].units) | {"block_velocity": "m/s"}
        return SystemResult(tt, data, self.chunk, sum(p.steps for p in parts),
                            sum(p.wall_time for p in parts), units=units)

    def get_state(self):
        return (self.sys.get_state(), self.rpm_now, self.t, len(self.parts),
                len(self.starts))

    def set_state(self, st) -> None:
        sysst, self.rpm_now, self.t, n_parts, n_starts = st
        self.sys.set_state(sysst)
        del self.parts[n_parts:]
        del self.starts[n_starts:]


def procedure_summary(res: SystemResult, proc: Procedure, starts: list) -> dict:
    """Per step the means over its second half (rpm, bit rpm, surface torque, the rock's
    force on the bit (WOB, never < 0) and the string's, hook load, ROP, block speed, the
    fraction of time off bottom), and surface_torque_mean, surface_torque_max,
    hook_load_mean over the second half of the run, with units."""
    from ..physics.coupled import OFF_BOTTOM_MODES

    ends = starts[1:] + [float(res.t[-1])]
    steps = []
    for s, a, b in zip(proc.steps, starts, ends, strict=True):
        m = (res.t >= a + 0.5 * (b - a)) & (res.t <= b)
        mean = {k: float(np.mean(res[k][m])) for k in ("omega_top", "omega_bit",
                                                        "torque_top", "force_bottom", "wob",
                                                        "hook_load", "rop", "block_velocity")}
        steps.append({"name": s.name, "t_start": a, "t_end": b,
                      "rpm": mean["omega_top"] * 30 / math.pi,
                      "bit_rpm": mean["omega_bit"] * 30 / math.pi,
                      "surface_torque": mean["torque_top"], "wob": mean["wob"],
                      "force_bottom": mean["force_bottom"],
                      "hook_load": mean["hook_load"], "rop_m_per_h": mean["rop"] * 3600,
                      "block_speed_m_per_h": mean["block_velocity"] * 3600,
                      "off_bottom_fraction": float(np.mean(np.isin(res["mode"][m],
                                                                   OFF_BOTTOM_MODES)))})
    k = res.t.size // 2
    tq = res["torque_top"][k:]
    return {"bottom": proc.bottom, "duration": proc.duration,
            "surface_torque_mean": float(np.mean(tq)), "surface_torque_max": float(tq.max()),
            "hook_load_mean": float(np.mean(res["hook_load"][k:])), "steps": steps,
            "units": {"rpm": "rpm", "surface_torque": "N m", "wob": "N (the rock's force on "
                      "the bit, never < 0)", "force_bottom": "N (the string's force on the "
                      "bit, < 0 pulling)", "hook_load": "N", "rop_m_per_h": "m/h",
                      "block_speed_m_per_h": "m/h (down > 0)", "off_bottom_fraction": "1",
                      "t_start": "s", "t_end": "s"},
            "wall_time": res.wall_time}


def run_procedure(preset, proc: Procedure, controller: str = "softspeed",
                  step: float = 1e-3, progress=None, through: str = "process",
                  fmus=None) -> tuple[SystemResult, list]:
    """Run ``proc`` on ``preset`` in process or through the FMUs (:class:`ProcedureRun`);
    (the record of the whole procedure, sampled every CHUNK, and the steps' start times)."""
    return ProcedureRun(preset, proc, controller, step, through, fmus).run(progress)


__all__ = ["Procedure", "Step", "ProcedureRun", "load_procedure", "run_procedure",
           "procedure_summary", "STEP_KEYS"]
