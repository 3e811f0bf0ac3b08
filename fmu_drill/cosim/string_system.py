"""The drilling system of three FMUs: TopDrive + DrillString + DrillBit (docs/fmi.md).

    TopDrive.omega_top         -> DrillString.omega_top        [rad/s]  (TopDrive state)
    DrillString.torque_top     -> TopDrive.tau_string          [N m]
    DrillString.omega_bottom   -> DrillBit.omega_top           [rad/s]
    DrillBit.torque_string     -> DrillString.torque_bottom    [N m]    (DrillBit state)
    DrillString.force_bottom   -> DrillBit.wob_in              [N]
    DrillBit.rop               -> DrillString.velocity_bottom  [m/s]    (DrillBit state, U')

The top drive and the bit output states only (no direct feedthrough); the string has
feedthrough (its top torque depends on the top speed, its bottom speed on the bottom torque
when it has no end inertia, its force on the bit on the bit's axial velocity), so neither loop
is algebraic. The DrillBit takes its weight from the string (``wob_from_input``); the hook
load is held (the DrillString's ``hook`` = 0), so a string of zero length passes the weight
W0 unchanged: today's two-FMU system. Gauss-Seidel order: top drive,
string, bit (as :class:`~fmu_drill.numerics.drilling_system.DrillingSystem`, which runs the
same models in one process). The DrillBit keeps its own spring C and inertia I: the lowest,
lumped part of the BHA.

:func:`string_starts` gives the start values of the three FMUs for a string preset
(models/presets/strings), with SoftSpeed tuned to the string's computed first mode and the
controllers' Z = the top section's impedance; :func:`cosimulate_string` runs the master and
returns the drilling metrics (MODEL.md section 7, the in-process system's
:func:`~fmu_drill.numerics.drilling_system.drilling_metrics`); :func:`write_string_ssp` writes
the SSP file of the system.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ..errors import ParameterError
from ..fmu.drillstring_slave import N_SECTIONS, N_STATIONS
from ..numerics.drilling_system import (
    SystemResult,
    drilling_metrics,
    first_mode_hz,
    motor_metrics,
    preset_system,
)
from ..physics.laws.rgd import AIR, AIRSTICK
from ..physics.string import DrillString, StringPreset, as_preset
from ..physics.topdrive import CONTROLLERS
from .master import CosimResult, FmuSpec, Master
from .ssp import write_system
from .system import SI_NAMES, fmu_dir

CONNECTIONS = [("topdrive.omega_top", "drillstring.omega_top"),
               ("drillstring.torque_top", "topdrive.tau_string"),
               ("drillstring.omega_bottom", "drillbit.omega_top"),
               ("drillbit.torque_string", "drillstring.torque_bottom"),
               ("drillstring.force_bottom", "drillbit.wob_in"),
               ("drillbit.rop", "drillstring.velocity_bottom")]
# (variable, unit, direction) of each connection: the table in docs/fmi.md
CONNECTION_TABLE = [("omega_top", "rad/s", "TopDrive -> DrillString"),
                    ("torque_top -> tau_string", "N m", "DrillString -> TopDrive"),
                    ("omega_bottom -> omega_top", "rad/s", "DrillString -> DrillBit"),
                    ("torque_string -> torque_bottom", "N m", "DrillBit -> DrillString"),
                    ("force_bottom -> wob_in", "N", "DrillString -> DrillBit"),
                    ("rop -> velocity_bottom", "m/s", "DrillBit -> DrillString")]
# the axial channel (a driller's procedure, the autodriller): the TopDrive moves the block,
# the DrillString's hook velocity held (its hook 1), on the weight and the ROP measured
AXIAL_CONNECTIONS = [("topdrive.block_velocity", "drillstring.velocity_hook"),
                     ("drillstring.force_bottom", "topdrive.wob_measured"),
                     ("drillbit.rop", "topdrive.rop_measured")]
ORDER = ["topdrive", "drillstring", "drillbit"]
FMUS = ("TopDrive", "DrillString", "DrillBit")
# the four-FMU system: a MudMotor between the string's bottom and the bit (docs/motor.md)
MOTOR_CONNECTIONS = [("topdrive.omega_top", "drillstring.omega_top"),
                     ("drillstring.torque_top", "topdrive.tau_string"),
                     ("drillstring.omega_bottom", "mudmotor.omega_stator"),
                     ("mudmotor.torque_stator", "drillstring.torque_bottom"),
                     ("mudmotor.omega_rotor", "drillbit.omega_top"),
                     ("drillbit.torque_string", "mudmotor.torque_load"),
                     ("drillstring.force_bottom", "drillbit.wob_in"),
                     ("drillbit.rop", "drillstring.velocity_bottom")]
# (variable, unit, direction, feedthrough of the output): the table in docs/motor.md
MOTOR_CONNECTION_TABLE = [
    ("omega_top", "rad/s", "TopDrive -> DrillString", "none (state)"),
    ("torque_top -> tau_string", "N m", "DrillString -> TopDrive", "on omega_top"),
    ("omega_bottom -> omega_stator", "rad/s", "DrillString -> MudMotor", "on torque_bottom"),
    ("torque_stator -> torque_bottom", "N m", "MudMotor -> DrillString", "none (a min(dp, "
     "dp_max), dp a state)"),
    ("omega_rotor -> omega_top", "rad/s", "MudMotor -> DrillBit", "none (state)"),
    ("torque_string -> torque_load", "N m", "DrillBit -> MudMotor", "none (state)"),
    ("force_bottom -> wob_in", "N", "DrillString -> DrillBit", "on velocity_bottom"),
    ("rop -> velocity_bottom", "m/s", "DrillBit -> DrillString", "none (state)")]
MOTOR_ORDER = ["topdrive", "drillstring", "mudmotor", "drillbit"]
MOTOR_FMUS = ("TopDrive", "DrillString", "MudMotor", "DrillBit")
MOTOR_RECORD = ["mudmotor.dp", "mudmotor.omega_motor"]
RECORD = ["topdrive.omega_top", "topdrive.tau_motor", "drillstring.torque_top",
          "drillstring.omega_bottom", "drillbit.omega_bit", "drillbit.torque_string",
          "drillbit.torque_bit", "drillbit.wob", "drillbit.rop", "drillbit.depth",
          "drillbit.mode", "drillstring.force_bottom", "drillstring.hook_load"]
# column of drilling_system.RECORD -> recorded FMU variable
_AS_INPROCESS = {"omega_top": "topdrive.omega_top", "tau_motor": "topdrive.tau_motor",
                 "torque_top": "drillstring.torque_top",
                 "omega_string_bottom": "drillstring.omega_bottom",
                 "omega_bit": "drillbit.omega_bit", "torque_string": "drillbit.torque_string",
                 "torque_bit": "drillbit.torque_bit", "wob": "drillbit.wob",
                 "rop": "drillbit.rop", "depth": "drillbit.depth", "mode": "drillbit.mode",
                 "force_bottom": "drillstring.force_bottom",
                 "hook_load": "drillstring.hook_load", "motor_dp": "mudmotor.dp",
                 "omega_motor": "mudmotor.omega_motor"}
_TD_FIELDS = ("J", "tau_max", "Z", "kp_stiff", "ki_stiff", "k_soft", "f_t", "Jc", "k_zt",
              "f_hp")


def string_values(string: DrillString) -> dict:
    """DrillString FMU parameters of a :class:`DrillString` (at most N_SECTIONS sections)."""
    secs = [s for s in string.sections if s.length > 0] or list(string.sections[:1])
    if len(secs) > N_SECTIONS:
        raise ParameterError("sections", len(secs), f"at most {N_SECTIONS} for the DrillString "
                             "FMU")
    out: dict = {"n_sections": len(secs), "end_inertia": string.end_inertia,
                 "mud_density": string.mud_density}
    for i, s in enumerate(secs, 1):
        out.update({f"length_{i}": s.length, f"od_{i}": s.od, f"id_{i}": s.id,
                    f"shear_modulus_{i}": s.material.G, f"young_modulus_{i}": s.material.E,
                    f"density_{i}": s.material.rho, f"damping_{i}": s.damping,
                    f"axial_damping_{i}": s.axial_damping})
    return out


def well_values(preset: StringPreset, wall_wob: float = 0.0,
                off_bottom: bool = False) -> dict:
    """DrillString FMU parameters of a preset's well: the survey stations (none for a
    vertical well: n_stations = 0), the wall friction, the lumped length and the weight on
    bit ``wall_wob`` [N] of the static tension the normal force is computed for."""
    w = preset.well
    st = w.trajectory.stations
    vertical = st.shape[0] == 2 and not np.any(st[:, 1:])
    out: dict = {"lumped_length": preset.lumped_length, "friction_static": w.friction_static,
                 "friction_dynamic": w.friction_dynamic,
                 "stribeck_speed": w.stribeck_speed or 0.0, "wall_wob": wall_wob,
                 "off_bottom": bool(off_bottom), "n_stations": 0 if vertical else len(st)}
    if vertical:
        return out
    if len(st) > N_STATIONS:
        raise ParameterError("survey", f"{len(st)} stations", f"at most {N_STATIONS} for the "
                             "DrillString FMU (resample the survey)")
    for k, (md, inc, azi) in enumerate(st.tolist(), 1):
        out.update({f"survey_md_{k}": md, f"survey_inc_{k}": inc, f"survey_azi_{k}": azi})
    return out


def string_starts(preset: str | StringPreset = "well-3km", controller: str = "softspeed",
                  rpm: float | None = None, wob: float | None = None, step: float = 1e-3,
                  string: DrillString | None = None, topdrive: dict | None = None,
                  off_bottom: bool = False, start: str = "steady",
                  autodriller=None, motor=None) -> dict:
    """Start values {"topdrive": ..., "drillstring": ..., "drillbit": ...} of a string preset.

    rpm: surface speed set-point (default the preset's); wob [N] (default the preset's);
    step [s]: the communication step, also the string's cell travel time (CFL 1 per step) and
    the bit's internal step (at most t* = sqrt(I/C)); string: replaces the preset's string;
    topdrive: overrides of the controller settings. SoftSpeed's f_t defaults to the string's
    first mode (top clamped, the bit inertia I at the bottom), Z to the top section's
    impedance, both as in :meth:`DrillingSystem.from_preset`. The preset's well (survey, wall
    friction) goes to the DrillString (:func:`well_values`), its normal force for the weight
    on bit (0 off bottom).

    off_bottom: the bit off bottom (no "drillbit" entry: TopDrive + DrillString, the bit's
    lumped inertia I the string's end inertia, no torque at the bottom, the string at rest
    axially), as ``DrillingSystem(off_bottom=True)``; start: "steady" or "rest" (the top
    drive and the string start at rest, as ``DrillingSystem(start="rest")``).

    autodriller: an :class:`~fmu_drill.physics.autodriller.AutodrillerParams` (on bottom): the
    TopDrive's axial channel moves the block (:data:`AXIAL_CONNECTIONS`, the DrillString's
    hook velocity held), taking over the steady block speed bumplessly, as
    ``DrillingSystem(autodriller=...)``.

    motor: a :class:`~fmu_drill.physics.mud_motor.MotorParams` (on bottom, steady start): a
    "mudmotor" entry (the four-FMU system, :func:`motor_values`), the bit turning at the
    surface speed plus the motor's, as ``DrillingSystem(motor=...)``.
    """
    from ..numerics.drillbit_model import DrillBitModel
    if start not in ("steady", "rest"):
        raise ParameterError("start", start, "'steady' (drilling, or off bottom rotating at "
                             "the set-point) or 'rest'")
    if motor is not None and (off_bottom or start != "steady"):
        raise ParameterError("motor", "off bottom" if off_bottom else start,
                             "a motor on bottom from steady drilling")
    p, string, bitp, tdp = preset_system(as_preset(preset), controller, rpm, wob, string,
                                         topdrive, motor)
    omega = tdp.omega_sp
    h_bit = min(step, bitp.t_star)
    t0 = DrillBitModel(bitp, h=h_bit).output_values()[1]  # steady torque on the string
    rest = start == "rest"
    ds = {**string_values(string), **well_values(p, 0.0 if off_bottom else bitp.W0, off_bottom),
          "dt": step, "cells": 0, "omega_init": 0.0 if rest else omega,
          "torque_init": 0.0 if off_bottom else t0,
          "velocity_init": 0.0 if off_bottom or rest else bitp.V0,
          "force_init": 0.0 if off_bottom else bitp.W0, "hook": 0}
    if off_bottom:  # the bit leaves the rock: the lumped BHA is the string's end
        ds["end_inertia"] = string.end_inertia + bitp.I
    out = {"topdrive": {"controller": CONTROLLERS.index(controller), "omega_sp": omega,
                        **{k: getattr(tdp, k) for k in _TD_FIELDS},
                        "hold_initial_torque": True, "start_at_rest": rest},
           "drillstring": ds}
    if not off_bottom:
        out["drillbit"] = {**{k: getattr(bitp, k) for k in SI_NAMES}, "friction": 0,
                           "h_internal": h_bit, "wob_from_input": True}
    if motor is not None:
        out["mudmotor"] = motor_values(motor, omega, bitp.Omega0, t0)
    if autodriller is not None:
        if off_bottom:
            raise ParameterError("autodriller", autodriller.mode, "on bottom (not off_bottom)")
        ad = autodriller
        ds["hook"] = 1  # the block's speed held at the top
        out["topdrive"].update({
            "autodriller": ad.code + 1,
            "ad_wob_setpoint" if ad.mode == "wob" else "ad_rop_setpoint": ad.setpoint,
            "ad_wob_max": ad.wob_max, f"ad_kp_{ad.mode}": ad.kp, f"ad_ki_{ad.mode}": ad.ki,
            "ad_v_min": ad.v_min, "ad_v_max": ad.v_max, "ad_wob_gain": ad.wob_gain,
            "ad_filter_time": ad.filter_time, "block_speed": 0.0 if rest else bitp.V0,
            "ad_wob_init": bitp.W0, "ad_rop_init": 0.0 if rest else bitp.V0})
    return out


def motor_values(motor, omega_s: float, omega_r: float, torque: float) -> dict:
    """MudMotor FMU start values: the motor's parameters and flow rate, running steadily at
    the rotor speed ``omega_r`` [rad/s] on a stator turning at ``omega_s`` [rad/s], carrying
    ``torque`` [N m] (dp = torque / a), as ``DrillingSystem`` starts it."""
    from ..physics.mud_motor import PARAMS

    return {**{k: getattr(motor, k) for k in PARAMS}, "omega_stator": omega_s,
            "torque_load": torque, "omega_rotor_init": omega_r, "dp_init": torque / motor.a}


def make_string_master(starts: dict, fmus: str | Path | None = None,
                       algorithm: str = "gauss-seidel",
                       record: list[str] | None = RECORD) -> Master:
    """A :class:`Master` of the three FMUs (Gauss-Seidel order top drive, string, bit), or of
    TopDrive + DrillString when ``starts`` has no "drillbit" (off bottom)."""
    d = fmu_dir(fmus, FMUS)
    specs = [FmuSpec("topdrive", d / "TopDrive.fmu", starts["topdrive"]),
             FmuSpec("drillstring", d / "DrillString.fmu", starts["drillstring"])]
    if "drillbit" not in starts:  # off bottom
        rec = None if record is None else [r for r in record if not r.startswith("drillbit.")]
        if rec is not None and "drillstring.bottom_stuck" not in rec:
            rec.append("drillstring.bottom_stuck")
        return Master(specs, CONNECTIONS[:2], algorithm=algorithm, order=ORDER[:2],
                      record=rec)
    order, conns = ORDER, CONNECTIONS
    if "mudmotor" in starts:  # the four-FMU system
        specs.append(FmuSpec("mudmotor", fmu_dir(fmus, MOTOR_FMUS) / "MudMotor.fmu",
                             starts["mudmotor"]))
        order, conns = MOTOR_ORDER, MOTOR_CONNECTIONS
        if record is not None:
            record = [*record, *(r for r in MOTOR_RECORD if r not in record)]
    specs.append(FmuSpec("drillbit", d / "DrillBit.fmu", starts["drillbit"]))
    if starts["drillstring"].get("hook") == 1:  # the TopDrive moves the block
        conns = conns + AXIAL_CONNECTIONS
        if record is not None and "topdrive.block_velocity" not in record:
            record = [*record, "topdrive.block_velocity"]
    return Master(specs, conns, algorithm=algorithm, order=order, record=record)


def as_system_result(res: CosimResult) -> SystemResult:
    """The record in the columns of the in-process system (drilling_system.RECORD); off
    bottom (no DrillBit) the bit's columns as the in-process system records them: its speed
    the string's bottom speed, no torque, weight or penetration, the mode off bottom or stuck
    off bottom (``drillstring.bottom_stuck``)."""
    data = {k: res[v] for k, v in _AS_INPROCESS.items() if v in res.data}
    if "drillbit.omega_bit" not in res.data and "drillstring.omega_bottom" in res.data:
        w = res["drillstring.omega_bottom"]
        zero = np.zeros_like(w)
        stuck = res["drillstring.bottom_stuck"] if "drillstring.bottom_stuck" in res.data \
            else zero
        data.update({"omega_bit": w, "torque_string": zero, "torque_bit": zero, "wob": zero,
                     "rop": zero, "depth": zero,
                     "mode": np.where(np.asarray(stuck) != 0, float(AIRSTICK), float(AIR))})
    return SystemResult(t=res.t, data=data, step=res.step, steps=res.steps,
                        wall_time=res.wall_time)


def cosimulate_string(preset: str | StringPreset = "well-3km", controller: str = "softspeed",
                      rpm: float | None = None, wob: float | None = None,
                      t_end: float = 60.0, step: float = 1e-3,
                      fmus: str | Path | None = None, algorithm: str = "gauss-seidel",
                      progress=None, record_every: int = 1,
                      keep: float | None = None, off_bottom: bool = False,
                      start: str = "steady", motor=None) -> tuple[CosimResult, dict]:
    """Run the three-FMU system (off_bottom: TopDrive + DrillString, :func:`string_starts`);
    return (record, summary: controller, ssi, stick_fraction, rop [m/s], mse [Pa],
    surface_torque_mean, surface_torque_max [N m], hook_load_mean [N], steps, wall_time [s],
    first_mode_hz, stick_slip_period [s] or None, friction_work [J], ...). Metrics over the
    second half of the kept record; record_every, keep [s]: what the record keeps (every K-th
    point of the trailing window; None: all), so memory is bounded. motor: a
    :class:`~fmu_drill.physics.mud_motor.MotorParams` (the four-FMU system) or None."""
    p = as_preset(preset)  # loaded once (a name), then passed on as the object
    _, _, bitp, _ = preset_system(p, controller, rpm, wob, motor=motor)
    starts = string_starts(p, controller, rpm, wob, step, off_bottom=off_bottom, start=start,
                           motor=motor)
    with make_string_master(starts, fmus, algorithm) as m:
        res = m.run(t_end, step, progress=progress, record_every=record_every, keep=keep)
        ds = m.fmus["drillstring"]
        work = float(ds.call("getReal", [ds.vr("friction_work")])[0])
    rec = as_system_result(res)
    met = {**drilling_metrics(rec, bitp.a), **motor_metrics(motor, rec)}
    f1 = first_mode_hz(p.string, end_inertia=bitp.I)
    w = p.well
    summary = {"controller": controller, "preset": p.name,
               "rpm": starts["topdrive"]["omega_sp"] * 30.0 / math.pi,
               "wob": 0.0 if off_bottom else bitp.W0, **met, "off_bottom": bool(off_bottom),
               "start": start, "friction_static": w.friction_static,
               "friction_dynamic": w.friction_dynamic, "friction_work": work,
               "steps": res.steps,
               "wall_time": res.wall_time, "first_mode_hz": f1,
               "f_t": starts["topdrive"]["f_t"], "Z": starts["topdrive"]["Z"],
               "cells": int(round(p.string.travel_time / step)), "t_end": t_end, "step": step,
               "algorithm": algorithm, "kept": getattr(res, "kept", None),
               "real_time_factor": t_end / res.wall_time if res.wall_time > 0 else math.inf}
    return res, summary


def write_string_ssp(path: str | Path, starts: dict, fmus: str | Path | None = None,
                     t_end: float = 60.0) -> Path:
    """SSP 1.0 archive of the three-FMU system (the FMUs copied into it); of TopDrive +
    DrillString when ``starts`` has no "drillbit" (off bottom); of the four-FMU system when
    it has a "mudmotor"."""
    if "mudmotor" in starts:
        d = fmu_dir(fmus, MOTOR_FMUS)
        files = {k: d / f"{n}.fmu" for k, n in zip(MOTOR_ORDER, MOTOR_FMUS, strict=True)}
        return write_system(path, files, MOTOR_CONNECTIONS, starts, t_end,
                            "StringMotorSystem")
    d = fmu_dir(fmus, FMUS)
    files = {"topdrive": d / "TopDrive.fmu", "drillstring": d / "DrillString.fmu"}
    if "drillbit" not in starts:
        return write_system(path, files, CONNECTIONS[:2], starts, t_end,
                            "StringOffBottomSystem")
    files["drillbit"] = d / "DrillBit.fmu"
    return write_system(path, files, CONNECTIONS, starts, t_end, "StringDrillingSystem")


__all__ = ["CONNECTIONS", "AXIAL_CONNECTIONS", "CONNECTION_TABLE", "ORDER", "FMUS", "RECORD",
           "MOTOR_CONNECTIONS", "MOTOR_CONNECTION_TABLE", "MOTOR_ORDER", "MOTOR_FMUS",
           "MOTOR_RECORD", "motor_values",
           "string_values", "well_values", "string_starts", "make_string_master",
           "as_system_result", "cosimulate_string", "write_string_ssp"]
