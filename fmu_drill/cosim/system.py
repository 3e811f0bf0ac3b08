"""The drilling system: DrillBit + TopDrive FMUs, their connections, a preset, metrics.

    TopDrive.omega_top   -> DrillBit.omega_top      [rad/s]
    DrillBit.torque_string -> TopDrive.tau_string   [N m]

``cosimulate`` builds the FMUs once per source version (cache folder), runs the master and
returns the result with the drilling metrics of MODEL.md section 7 over the settled part.
"""

from __future__ import annotations

import hashlib
import math
import os
from pathlib import Path

from ..errors import ParameterError
from ..physics.topdrive import CONTROLLERS
from .build import (
    GUARD_SOURCE,
    SLAVES,
    build_fmus,
    bundle_closures,
    bundle_modules,
    render_script,
)
from .master import CosimResult, FmuSpec, Master

CONNECTIONS = [("topdrive.omega_top", "drillbit.omega_top"),
               ("drillbit.torque_string", "topdrive.tau_string")]
RECORD = ["drillbit.omega_bit", "drillbit.torque_string", "drillbit.torque_bit", "drillbit.wob",
          "drillbit.depth_of_cut", "drillbit.rop", "drillbit.depth", "drillbit.t_n",
          "drillbit.phi_bit", "drillbit.phi_top", "drillbit.mode",
          "topdrive.omega_top", "topdrive.tau_motor"]
# The stick and off-bottom flags are derived from the recorded mode (drillbit_flags): one Real
# read per step instead of a second FMI call for the two Boolean outputs, which stay exported.
SI_NAMES = ("a", "n", "eps", "zeta", "sigma", "l", "mu", "gamma", "I", "M", "C", "W0", "Omega0")


def source_digest() -> str:
    """Hash of everything that goes into the FMUs (the cache key): the files of each FMU's
    bundle (the import closure of its slave, the same file set the build copies), its rendered
    script and the status guard's C source."""
    h = hashlib.sha256()
    for name, c in bundle_closures().items():
        h.update(f"{name}\0".encode())
        h.update(render_script(name, bundle_modules(c)).encode())
        for f, rel in zip(c.files(), c.relative(), strict=True):
            h.update(f"\0{rel}\0".encode())
            h.update(f.read_bytes())
    h.update(GUARD_SOURCE.read_bytes())
    return h.hexdigest()[:16]


def fmu_dir(out: str | Path | None = None,
            names: tuple[str, ...] = ("DrillBit", "TopDrive")) -> Path:
    """Folder holding the FMUs ``names`` (default the two-FMU system's), built when missing or
    out of date (the cache folder gets every FMU of ``SLAVES``)."""
    if out is None:
        base = Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache"))
        out = base / "fmu-drill" / f"fmus-{source_digest()}"
        names = tuple(SLAVES)
    out = Path(out)
    if not all((out / f"{n}.fmu").exists() for n in names):
        build_fmus(out)
    return out


def drillbit_start(preset: str | None = None, friction: int = 0,
                   h_internal: float = 0.0) -> dict:
    """Start values of the DrillBit FMU: the SI preset (default: the FMU's own defaults)."""
    start = {"friction": friction, "h_internal": h_internal}
    if preset:
        from ..physics.coupled import SIParams, load_preset

        p = load_preset(preset)
        if not isinstance(p, SIParams):
            raise ParameterError("preset", preset, "an SI preset (a field-like parameter set)")
        start.update({k: getattr(p, k) for k in SI_NAMES})
    return start


def topdrive_start(controller: str, omega_sp: float, **extra) -> dict:
    if controller not in CONTROLLERS:
        raise ParameterError("controller", controller, "one of " + ", ".join(CONTROLLERS))
    return {"controller": CONTROLLERS.index(controller), "omega_sp": omega_sp, **extra}


def make_master(controller: str = "softspeed", preset: str | None = None,
                algorithm: str = "gauss-seidel", fmus: str | Path | None = None,
                drillbit: dict | None = None, topdrive: dict | None = None,
                record: list[str] | None = RECORD) -> Master:
    """A :class:`Master` of the two-FMU system (TopDrive first in Gauss-Seidel order)."""
    d = fmu_dir(fmus)
    db = drillbit_start(preset)
    db.update(drillbit or {})
    omega_sp = db.get("Omega0", 6.283)
    td = topdrive_start(controller, omega_sp)
    td.update(topdrive or {})
    return Master([FmuSpec("topdrive", d / "TopDrive.fmu", td),
                   FmuSpec("drillbit", d / "DrillBit.fmu", db)], CONNECTIONS,
                  algorithm=algorithm, record=record)


def drillbit_flags(res: CosimResult) -> CosimResult:
    """Add "drillbit.stuck" and "drillbit.off_bottom" (0/1) from the recorded "drillbit.mode"
    (physics.coupled.stuck_flags of the CoupledMode codes the FMU outputs) where missing."""
    from ..physics.coupled import stuck_flags

    mode = res.data.get("drillbit.mode")
    if mode is not None:
        stuck, off = stuck_flags(mode)
        res.data.setdefault("drillbit.stuck", stuck)
        res.data.setdefault("drillbit.off_bottom", off)
    return res


def metrics(res: CosimResult, a: float, settle: float = 0.5) -> dict:
    """MODEL.md section 7 over the last ``1 - settle`` of the run
    (:func:`fmu_drill.numerics.metrics.sampled_metrics`), inside the kept window of a long run
    (``res.kept``); ``t_settle`` [s] is where the settled part starts."""
    from ..numerics.metrics import sampled_metrics

    drillbit_flags(res)
    kept = res.kept or {}
    if kept.get("t_start", res.t[0]) <= kept.get("run_start", res.t[0]):
        k = int(settle * (res.t.size - 1))  # the whole run is kept: the last 1 - settle rows
    else:
        start = kept["run_start"]
        k = int(res.t.searchsorted(start + settle * (res.t[-1] - start) - 1e-9 * res.step))
    out = sampled_metrics(*(res[f"drillbit.{n}"][k:] for n in (
        "omega_bit", "rop", "torque_bit", "wob", "stuck", "off_bottom", "torque_string")),
        a=a)
    out["t_settle"] = float(res.t[k])
    return out


def cosimulate(controller: str = "softspeed", preset: str | None = None, t_end: float = 20.0,
               step: float = 1e-3, algorithm: str = "gauss-seidel",
               fmus: str | Path | None = None, drillbit: dict | None = None,
               topdrive: dict | None = None, progress=None, record_every: int = 1,
               keep: float | None = None) -> tuple[CosimResult, dict]:
    """Run the system; return (result, summary with the metrics and run figures).

    record_every, keep: what the record keeps (every K-th communication point of the trailing
    ``keep`` seconds; None: the whole run), see :meth:`Master.run`; the summary's ``kept``
    says what was kept and the metrics use the settled part inside it."""
    with make_master(controller, preset, algorithm, fmus, drillbit, topdrive) as m:
        a = m.fmus["drillbit"].vars["a"].start
        if drillbit and "a" in drillbit:
            a = drillbit["a"]
        elif preset:
            a = drillbit_start(preset)["a"]
        res = drillbit_flags(m.run(t_end, step, progress=progress,
                                   record_every=record_every, keep=keep))
    summary = {"controller": controller, "preset": preset, "algorithm": algorithm,
               **metrics(res, float(a)), "steps": res.steps, "wall_time": res.wall_time,
               "t_end": t_end, "step": step,
               "real_time_factor": t_end / res.wall_time if res.wall_time > 0 else math.inf,
               "kept": dict(res.kept)}
    return res, summary
