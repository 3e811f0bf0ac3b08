"""Build the FMI 3.0 co-simulation FMUs (``fmu-drill build --fmi 3``) through pythonfmu3.

Every FMU of :data:`.build.SLAVES` gets an FMI 3.0 twin, ``<Name>_fmi3.fmu`` (model
identifier ``<Name>``), beside the FMI 2.0 ``<Name>.fmu``: the same slave class
(:mod:`fmu_drill.fmu.slave3` forwards each call to it), the same bundle (the import closure of
the slave, plus ``fmu/slave3``), the same ahead-of-time kernels (:func:`.build.aot_kernel`).
The script is rendered from ``models/fmu3_slave_template.py`` with the loader of the FMI 2.0
template copied in (:func:`render_script3`), under its own module name
(``fmu_drill_<name>_slave3``) and bundle name (``_fmu_drill_rt3_<name>``), so an FMI 2.0 and
an FMI 3.0 FMU of one component run side by side in one host.

The FMI 3.0 FMU also carries pythonfmu 0.7's Python files (``resources/pythonfmu``, no
binaries): the FMI 2.0 slave class it wraps subclasses ``pythonfmu.Fmi2Slave``. Its Linux
binary is the FMI 3.0 status guard (``fmi3_guard.c``, compiled here, cached in
``~/.cache/fmu-drill/guard3-<key>``) in front of pythonfmu3's library: fmi3Error for a refused
call, unimplemented functions refused instead of aborting the host (docs/fmi.md, "FMI 3.0").
"""

from __future__ import annotations

import importlib.util
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

from .build import (
    AOT_FMUS,
    SLAVES,
    TEMPLATE,
    aot_kernel,
    bundle_closures,
    bundle_modules,
    c_library,
    log,
    make_bundle,
    put_in_front,
    render_script,
    ship_kernel,
    template_path,
)
from .bundle import ROOT, BuildError, Closure, closure

TEMPLATE3 = "fmu3_slave_template.py"  # in models/ (package data fmu_drill_models)
LOADER_END = "# pythonfmu 0.7 executes this script again"  # where the FMI 2.0 loader ends
SUFFIX = "_fmi3"  # <Name>_fmi3.fmu
GUARD3_SOURCE = Path(__file__).with_name("fmi3_guard.c")

_CHILD3 = """
import sys
from pythonfmu3.builder import FmuBuilder
script, out = sys.argv[1:3]
FmuBuilder.build_FMU(script, dest=out, project_files=sys.argv[3:],
                     canGetAndSetFMUState=True, canSerializeFMUState=True,
                     canHandleVariableCommunicationStepSize=True)
"""


def fmu_file(name: str) -> str:
    """The FMI 3.0 FMU's file name."""
    return f"{name}{SUFFIX}.fmu"


def closures3(names: tuple[str, ...] = tuple(SLAVES)) -> dict[str, Closure]:
    """{FMU name: the closure of its slave module and of ``fmu.slave3``}."""
    extra = closure(f"{ROOT}.fmu.slave3")
    out = {}
    for name, c in bundle_closures(names).items():
        out[name] = Closure(c.root, {**extra.modules, **c.modules})
    return out


def render_script3(name: str, modules: list[str] | None = None, law: str = "rgd") -> str:
    """The FMI 3.0 script of ``name``: the FMI 3.0 template with the FMI 2.0 template's
    loader, both rendered (:func:`.build.render_script`)."""
    if modules is None:
        modules = bundle_modules(closures3((name,))[name])
    two = render_script(name, modules, law)
    runtime2 = SLAVES[name].runtime(name)
    runtime3 = f"_fmu_drill_rt3_{name.lower()}"
    lines = two.split("\n")
    try:
        end = next(i for i, ln in enumerate(lines) if ln.startswith(LOADER_END))
        start = next(i for i, ln in enumerate(lines) if ln.startswith("import "))
    except StopIteration:
        raise BuildError(f"{TEMPLATE}: the loader's start ('import ...') or end "
                         f"({LOADER_END!r}) is missing") from None
    loader = "\n".join(lines[start:end]).rstrip() + "\n"
    loader = loader.replace(f'"{runtime2}"', f'"{runtime3}"')
    text = (template_path().parent / TEMPLATE3).read_text(encoding="utf-8")
    spec = SLAVES[name]
    base = spec.base if (name != "DrillBit" or law == "rgd") else f"slave_class({law!r})"
    values = {"# __fmu_loader__": loader, "__fmu_class__": name, "__fmu_lower__": name.lower(),
              "__fmu_doc__": spec.doc, "__fmu_slave__": spec.module, "__fmu_base__": base,
              "__fmu_runtime__": runtime3}
    for key, value in values.items():
        if key not in text:
            raise BuildError(f"{TEMPLATE3}: placeholder {key} missing")
        text = text.replace(key, value)
    if "__fmu_" in text:
        raise BuildError(f"{TEMPLATE3}: unknown placeholder near "
                         f"{text[text.index('__fmu_'):][:40]!r}")
    compile(text, f"fmu_drill_{name.lower()}_slave3.py", "exec")
    return text


def pythonfmu_files(dest: Path) -> Path:
    """pythonfmu's Python files (no binaries, no tests) copied into ``dest/pythonfmu``."""
    spec = importlib.util.find_spec("pythonfmu")
    if spec is None or spec.origin is None:
        raise BuildError("pythonfmu is not installed (the FMI 3.0 FMUs wrap its slave class)")
    src = Path(spec.origin).parent
    out = dest / "pythonfmu"
    out.mkdir(parents=True)
    for f in src.glob("*.py"):
        shutil.copy2(f, out / f.name)
    return out


def guard3_library() -> Path | None:
    """The FMI 3.0 status guard compiled for this platform (cached per source), or None with a
    logged warning (the FMUs are then built without it: docs/fmi.md, "FMI 3.0")."""
    lib, why = c_library(GUARD3_SOURCE, "guard3", ("-ldl", "-lpthread"))
    if lib is None:
        log.warning("the FMI 3.0 status guard is not built (%s): the FMI 3.0 FMUs return "
                    "fmi3OK for refused calls and abort the host on unimplemented ones", why)
    return lib


def install_guard3(fmu: Path, model: str, guard: Path) -> None:
    """Put ``guard`` in front of pythonfmu3's Linux binary inside ``fmu`` (rewritten in
    place): ``binaries/x86_64-linux/<model>.so`` becomes ``<model>_pythonfmu3.so``."""
    put_in_front(fmu, guard, f"binaries/x86_64-linux/{model}.so",
                 f"binaries/x86_64-linux/{model}_pythonfmu3.so")


def build_fmus3(out_dir: str | Path = ".", names: tuple[str, ...] = tuple(SLAVES),
                python: str | None = None, compiled_kernel: bool = True,
                law: str = "rgd") -> dict[str, Path]:
    """Build the FMI 3.0 FMUs of ``names`` into ``out_dir`` as ``<Name>_fmi3.fmu``; return
    {name: path}. Same arguments as :func:`.build.build_fmus`."""
    from ..physics.laws import get

    get(law)
    closures = closures3(tuple(names))
    out = Path(out_dir).resolve()
    out.mkdir(parents=True, exist_ok=True)
    exts = {name: aot_kernel(python, name, law) for name in names
            if compiled_kernel and name in AOT_FMUS}
    guard = guard3_library()
    env = {**os.environ, "PYTHONDONTWRITEBYTECODE": "1"}
    result = {}
    with tempfile.TemporaryDirectory(prefix="fmu_drill_bundle3_") as tmp:
        for name in names:
            work = Path(tmp) / name
            bundle = make_bundle(work, closures[name])
            ext = exts.get(name)
            if ext is not None:
                ship_kernel(ext, bundle / "numerics")
            pfmu = pythonfmu_files(work)
            script = work / f"fmu_drill_{name.lower()}_slave3.py"
            script.write_text(render_script3(name, bundle_modules(closures[name]), law),
                              encoding="utf-8")
            dest = Path(tmp) / f"out-{name}"
            proc = subprocess.run([python or sys.executable, "-c", _CHILD3, str(script),
                                   str(dest), str(bundle), str(pfmu)],
                                  capture_output=True, text=True, cwd=tmp, env=env)
            built = dest / f"{name}.fmu"
            if proc.returncode != 0 or not built.exists():
                raise BuildError(f"building {fmu_file(name)} failed:\n{proc.stdout}\n"
                                 f"{proc.stderr}")
            if guard is not None:
                install_guard3(built, name, guard)
            path = out / fmu_file(name)
            shutil.move(str(built), path)
            result[name] = path
    return result




def write_fmi3_ssps(out_dir: str | Path, fmus_dir: str | Path | None = None,
                    preset: str = "well-3km", law: str = "rgd") -> dict[str, Path]:
    """The SSP files of the systems with the FMI 3.0 FMUs (copied in): the two-FMU drilling
    system (SoftSpeed, the DrillBit's built-in field-like set, as ``cosim``), the three-FMU
    string system of ``preset`` on bottom and TopDrive + DrillString off bottom (as ``cosim
    --string``) and the four-FMU system of ``well-3km-motor`` (with the MudMotor, as ``cosim
    --string well-3km-motor``). SSP 1.0 (the SSD format does not depend on the FMI version;
    checked against the schemas like every file this package writes). With a DrillBit of
    another bit-rock law than rgd the three- and four-FMU files are not written (a string
    preset's start values are the RGD bit's parameters; a warning is logged)."""
    from .ssp import write_system
    from .string_system import CONNECTIONS as STRING_CONNECTIONS
    from .string_system import string_starts
    from .system import CONNECTIONS, drillbit_start, topdrive_start

    out = Path(out_dir)
    d = Path(fmus_dir) if fmus_dir is not None else out
    files = {"topdrive": d / fmu_file("TopDrive"), "drillbit": d / fmu_file("DrillBit"),
             "drillstring": d / fmu_file("DrillString"), "mudmotor": d / fmu_file("MudMotor")}
    two = {"topdrive": topdrive_start("softspeed", 6.283), "drillbit": drillbit_start(None)}
    result = {"DrillingSystem": write_system(
        out / f"DrillingSystem{SUFFIX}.ssp", {k: files[k] for k in ("topdrive", "drillbit")},
        CONNECTIONS, two, 20.0, "DrillingSystem")}
    if law == "rgd":
        on = string_starts(preset, "softspeed")
        result["StringDrillingSystem"] = write_system(
            out / f"StringDrillingSystem{SUFFIX}.ssp",
            {k: files[k] for k in ("topdrive", "drillstring", "drillbit")},
            STRING_CONNECTIONS, on, 60.0, "StringDrillingSystem")
        result["StringMotorSystem"] = write_motor_ssp(out / f"StringMotorSystem{SUFFIX}.ssp",
                                                      files)
    else:
        log.warning("no StringDrillingSystem%s.ssp for the bit-rock law %s: the string "
                    "presets' start values are the RGD bit's", SUFFIX, law)
    off = string_starts(preset, "softspeed", off_bottom=True)
    result["StringOffBottomSystem"] = write_system(
        out / f"StringOffBottomSystem{SUFFIX}.ssp",
        {k: files[k] for k in ("topdrive", "drillstring")}, STRING_CONNECTIONS[:2], off, 60.0,
        "StringOffBottomSystem")
    return result


def write_motor_ssp(path: Path, files: dict, preset: str = "well-3km-motor") -> Path:
    """The four-FMU SSP file of ``preset`` (its [motor]) with the FMUs ``files`` {instance:
    path} (FMI 2.0 or 3.0: the same start values and connections)."""
    from ..physics.string import load_string_preset
    from .ssp import write_system
    from .string_system import MOTOR_CONNECTIONS, MOTOR_ORDER, string_starts

    p = load_string_preset(preset)
    starts = string_starts(p, "softspeed", motor=p.motor)
    return write_system(path, {k: files[k] for k in MOTOR_ORDER}, MOTOR_CONNECTIONS, starts,
                        60.0, "StringMotorSystem")


__all__ = ["TEMPLATE3", "write_motor_ssp", "fmu_file", "closures3", "render_script3", "build_fmus3",
           "pythonfmu_files", "write_fmi3_ssps"]
