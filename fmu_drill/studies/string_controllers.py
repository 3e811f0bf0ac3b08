"""Top-drive controllers on the distributed string: reflection at the top, and a comparison.

**Reflection coefficient** (:func:`measure_reflection`). A torsional wave packet is sent up a
long uniform pipe (the preset's top section, no damping) that ends at the top drive under the
controller; the top drive holds a steady rotation against a steady string torque. At the top
face the arriving Riemann invariant b = omega - T/Z (incident wave) and the leaving one
a = 2 omega_top - b (reflected) are recorded at every step; over a window that ends before
the reflected wave comes back from the bottom, the torque-wave reflection is

    R(f) = -A(f)/B(f),    A, B the Fourier transforms of the perturbations of a and b

(a torque wave carries T = -Z b/2 upwards and T = Z a/2 downwards). It is compared with the
analytic R = (Zc(i w) - Z)/(Zc(i w) + Z) of the controller's boundary impedance Zc
(:func:`fmu_drill.physics.string.top_reflection`). The measured value contains the discrete
top drive (implicit Euler, ZTorque's one-step lag): the difference is what the sampled
controller adds.

**Comparison** (:func:`compare_controllers`): the in-process drilling system
(:class:`~fmu_drill.numerics.drilling_system.DrillingSystem`, the same models as the three-FMU
system, tested equal to it) on a string preset for each controller and surface speed
set-point; metrics of MODEL.md section 7 over the second half of each run. SSI =
(max omega_bit - min omega_bit)/(2 mean omega_bit) over that window.
"""

from __future__ import annotations

import math
import time

import numpy as np

from ..numerics.drilling_system import DrillingSystem, drilling_metrics, preset_system
from ..numerics.string_kernel import StringModel
from ..physics.string import DrillString, Section, StringPreset, as_preset, top_reflection
from ..physics.topdrive import CONTROLLERS, TopDrive, TopDriveParams

FREQS = (0.02, 0.05, 0.1, 0.15, 0.2, 0.3, 0.5, 0.7, 1.0, 1.5, 2.0)  # Hz, the table's


def tuned_topdrive(preset: str | StringPreset = "well-3km", controller: str = "softspeed",
                   rpm: float | None = None) -> TopDriveParams:
    """The controller as the drilling system of ``preset`` runs it (SoftSpeed's f_t = the
    string's first mode with the bit inertia at the bottom; Z = the top section's): the
    top drive of :func:`.drilling_system.preset_system`."""
    return preset_system(as_preset(preset), controller, rpm)[3]


def measure_reflection(params: TopDriveParams, pipe: Section, freqs=FREQS, dt: float = 1e-3,
                       window: float = 40.0, sigma: float = 0.08, amplitude: float = 0.05,
                       torque: float = 5e3) -> dict:
    """Reflection of a torsional wave at the top drive ``params`` on a long ``pipe``.

    dt [s] step (string cell travel time, top-drive step); window [s] of the Fourier
    transforms; sigma [s] width of the Gaussian wave packet (in time), amplitude [rad/s] of its
    angular velocity; torque [N m] steady string torque. Returns freqs [Hz], measured (complex
    R), analytic (complex R), the pipe's Z and the run's cells and wall time.
    """
    t_arrive = 8 * sigma  # the packet's centre reaches the top then
    length = pipe.c * (window - t_arrive) / 2.0 + pipe.c * t_arrive  # return after the window
    nsec = max(1, int(math.ceil(length / 2e4)))
    sec = Section(length / nsec, pipe.od, pipe.id, pipe.material, 0.0, "pipe")
    st = StringModel(DrillString((sec,) * nsec), dt=dt)
    omega0 = params.omega_sp
    td = TopDrive(params, omega0=omega0)
    st.set_steady(omega0, torque)
    z = float(st.Z[0])
    b_ss, a_ss = omega0 - torque / z, omega0 + torque / z
    x = st.profile()["x"]
    st.b[:] += 2.0 * amplitude * np.exp(-0.5 * ((x / pipe.c - t_arrive) / sigma) ** 2)
    tau_top = st.torque_top()
    td.preload(torque)
    n = int(round(window / dt))
    bin_ = np.empty(n)
    aout = np.empty(n)
    w0 = time.perf_counter()
    for k in range(n):
        td.step(dt, tau_top)
        w = td.omega
        b0 = float(st.b[0])
        bin_[k] = b0 - b_ss
        aout[k] = 2.0 * w - b0 - a_ss
        st.set_inputs(omega_top=w)
        st.advance((k + 1) * dt)
        tau_top = st.torque_top()
    wall = time.perf_counter() - w0
    t = (np.arange(n) + 0.5) * dt
    f = np.asarray(freqs, dtype=float)
    e = np.exp(-2j * math.pi * np.outer(f, t))
    meas = -(e @ aout) / (e @ bin_)
    return {"freqs": f, "measured": meas, "analytic": top_reflection(params, f, z), "Z": z,
            "cells": st.cells, "wall_time": wall, "tail": float(np.max(np.abs(aout[-n // 20:]))
                                                            / np.max(np.abs(aout)))}


def reflection_study(preset: str | StringPreset = "well-3km", freqs=None,
                     dt: float = 1e-3) -> dict:
    """:func:`measure_reflection` for the three controllers tuned to ``preset``'s string."""
    p = as_preset(preset)  # loaded once (a name), then passed on as the object
    pipe = p.string.sections[0]
    freqs = np.geomspace(0.02, 3.0, 40) if freqs is None else np.asarray(freqs, dtype=float)
    out = {}
    for c in CONTROLLERS:
        params = tuned_topdrive(p, c)
        out[c] = measure_reflection(params, pipe, freqs, dt=dt)
        out[c]["f_t"] = params.f_t
    return out


def compare_controllers(preset: str | StringPreset = "well-3km",
                        rpms=(40, 60, 80, 100, 120, 140, 160), controllers=CONTROLLERS,
                        t_end: float = 60.0, step: float = 1e-3, progress=None) -> dict:
    """Metrics per controller and set-point: {controller: [summary per rpm]} (in process)."""
    p = as_preset(preset)  # loaded once (a name), then passed on as the object
    out: dict = {c: [] for c in controllers}
    for c in controllers:
        for rpm in rpms:
            sys_ = DrillingSystem.from_preset(p, controller=c, rpm=float(rpm), step=step)
            res = sys_.run(t_end)
            m = drilling_metrics(res, sys_.bit_params.a)
            out[c].append({"rpm": float(rpm), **m, "wall_time": res.wall_time})
            if progress is not None:
                progress(c, rpm)
    return out


__all__ = ["FREQS", "tuned_topdrive", "measure_reflection", "reflection_study",
           "compare_controllers"]
