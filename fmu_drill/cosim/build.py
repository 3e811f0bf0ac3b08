"""Build DrillBit.fmu, TopDrive.fmu, DrillString.fmu and MudMotor.fmu.

Each FMU carries, as resources, pythonfmu's runtime, its script and exactly the modules of
``fmu_drill`` its slave can import (:mod:`.bundle`: the import closure of
``fmu_drill.fmu.<x>_slave``, computed from the source at build time; no CLI, plotting,
studies or host code, hence no matplotlib). The script is rendered from the one template
``models/fmu_slave_template.py`` (:func:`render_script`) with the FMU's unique module name and
slave class; it imports the bundle inside the FMU under a private package name with numba
disabled, so the FMU runs in any Python host that has numpy and scipy. The build runs in a
fresh interpreter: pythonfmu's builder imports the slave script, and a host that has imported a
module of that name would clash with the FMU (FMI-NOTES.md).

DrillBit.fmu also carries the coupled kernel compiled ahead of time for this platform
(:mod:`fmu_drill.numerics.coupled_aot`, numba.pycc; cached per kernel source in
``~/.cache/fmu-drill/aot-<key>``), and DrillString.fmu the string stepper
(:mod:`fmu_drill.numerics.string_aot`, ``aot-string-<key>``). Without numba.pycc or a C
compiler an FMU is built without it (a warning is logged) and runs the pure-Python/numpy code.

Each FMU's Linux binary is the status guard (``fmi2_guard.c``, compiled here with the C
compiler, cached in ``~/.cache/fmu-drill/guard-<key>``) in front of pythonfmu's library, which
moves to ``binaries/linux64/<model>_pythonfmu.so``: it gives the FMUs FMI 2.0 error statuses
and keeps a host from crashing after a failure inside pythonfmu (docs/fmi.md, "Errors").
Without a C compiler the FMUs are built without it (a warning is logged).
"""

from __future__ import annotations

import hashlib
import logging
import os
import shutil
import subprocess
import sys
import tempfile
import zipfile
from dataclasses import dataclass
from pathlib import Path

from .bundle import ROOT, BuildError, Closure, closure

__all__ = ["BuildError", "SLAVES", "TEMPLATE", "bundle_closures", "bundle_modules", "render_script",
           "make_bundle", "build_fmus", "aot_kernel", "guard_library", "c_library",
           "variant_files", "ship_kernel"]


@dataclass(frozen=True)
class SlaveDef:
    """One FMU: its slave module in ``fmu_drill.fmu``, the slave class there, a one-line
    description (the script's docstring)."""

    module: str
    base: str
    doc: str

    def script(self, name: str) -> str:
        """The FMU script's file name (its module name is unique per FMU)."""
        return f"fmu_drill_{name.lower()}_slave.py"

    def runtime(self, name: str) -> str:
        """The private package name of the FMU's bundle in a host."""
        return f"_fmu_drill_rt_{name.lower()}"


SLAVES = {
    "DrillBit": SlaveDef("drillbit_slave", "DrillBitSlave",
                         "the coupled bit-rock model of fmu_drill in SI "
                         "(numerics.drillbit_model.DrillBitModel), with its Jacobian exported"),
    "TopDrive": SlaveDef("topdrive_slave", "TopDriveSlave",
                         "top-drive inertia with a torque limit and three controllers "
                         "(physics.topdrive, MODEL.md section 6)"),
    "DrillString": SlaveDef("drillstring_slave", "DrillStringSlave",
                            "the distributed drill string, torsional and axial waves "
                            "(numerics.string_kernel.DrillStringModel)"),
    "MudMotor": SlaveDef("mudmotor_slave", "MudMotorSlave",
                         "a positive-displacement mud motor between the string's bottom and "
                         "the bit (physics.mud_motor)"),
}
TEMPLATE = "fmu_slave_template.py"  # in models/ (package data fmu_drill_models)
# FMUs that carry a kernel compiled ahead of time: FMU -> (module in numerics, cache prefix)
AOT_FMUS = {"DrillBit": ("coupled_aot", "aot"), "DrillString": ("string_aot", "aot-string")}
log = logging.getLogger(__name__)


def bundle_closures(names: tuple[str, ...] = tuple(SLAVES)) -> dict[str, Closure]:
    """{FMU name: the import closure of its slave module} (:func:`.bundle.closure`)."""
    for name in names:
        if name not in SLAVES:
            raise ValueError(f"unknown FMU {name!r}: one of {', '.join(SLAVES)}")
    return {name: closure(f"{ROOT}.fmu.{SLAVES[name].module}") for name in names}


def render_script(name: str, modules: list[str] | None = None, law: str = "rgd") -> str:
    """The FMU script of ``name``: the template with its placeholders filled in.

    modules: the bundle's modules (names inside fmu_drill, imported in this order while numba
    is disabled; default: the closure of the slave, ``jit`` first). law: the DrillBit's
    bit-rock law (its slave class ``drillbit_slave.slave_class(law)``)."""
    spec = SLAVES[name]
    if modules is None:
        modules = bundle_modules(bundle_closures((name,))[name])
    text = template_path().read_text(encoding="utf-8")
    base = spec.base
    doc = spec.doc
    if name == "DrillBit" and law != "rgd":
        base = f"slave_class({law!r})"
        doc = f"{doc}; bit-rock law {law}"
    values = {"__fmu_class__": name, "__fmu_lower__": name.lower(), "__fmu_doc__": doc,
              "__fmu_slave__": spec.module, "__fmu_base__": base,
              "__fmu_runtime__": spec.runtime(name), "__fmu_modules__": " ".join(modules)}
    for key, value in values.items():
        if key not in text:
            raise BuildError(f"{TEMPLATE}: placeholder {key} missing")
        text = text.replace(key, value)
    if "__fmu_" in text:
        raise BuildError(f"{TEMPLATE}: unknown placeholder near "
                         f"{text[text.index('__fmu_'):][:40]!r}")
    compile(text, spec.script(name), "exec")  # a SyntaxError here is a broken template
    return text


def template_path() -> Path:
    """The FMU script template: package data of ``fmu_drill_models`` (the repository's
    ``models/``), wherever the package is installed; ``$FMU_DRILL_MODELS`` moves the presets
    only."""
    from importlib.resources import files

    return Path(str(files("fmu_drill_models"))) / TEMPLATE


def bundle_modules(c: Closure) -> list[str]:
    """The modules of closure ``c`` relative to fmu_drill, ``jit`` first (it reads
    FMU_DRILL_NO_NUMBA once, at its import), then sorted; the root package itself omitted."""
    rel = sorted(m.removeprefix(ROOT + ".") for m in c.modules if m != ROOT)
    return sorted(rel, key=lambda m: m != "jit")


def make_bundle(dest: Path, c: Closure) -> Path:
    """Copy the files of closure ``c`` into ``dest/fmu_drill`` (and nothing else)."""
    for f, rel in zip(c.files(), c.relative(), strict=True):
        target = dest / rel
        target.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(f, target)
    return dest / ROOT


_CHILD = """
import sys
from pythonfmu.builder import FmuBuilder
script, out, bundle = sys.argv[1:4]
FmuBuilder.build_FMU(script, dest=out, project_files=[bundle],
                     canGetAndSetFMUstate=True, canSerializeFMUstate=True)
"""

_AOT_CHILD = """
import importlib, sys
mod = importlib.import_module("fmu_drill.numerics." + sys.argv[2])
print(mod.compile_extension(sys.argv[1], *sys.argv[3:]))
"""


def aot_kernel(python: str | None = None, fmu: str = "DrillBit",
               law: str = "rgd") -> Path | None:
    """The ahead-of-time compiled kernel of ``fmu`` (:data:`AOT_FMUS`; the DrillBit's for the
    bit-rock law ``law``) for this platform (built once per kernel source, in a fresh
    interpreter with numba enabled), or None with a logged warning."""
    import importlib

    module, prefix = AOT_FMUS[fmu]
    aot = importlib.import_module(f"{__package__.rsplit('.', 1)[0]}.numerics.{module}")
    per_law = hasattr(aot, "ext_name")  # the coupled kernel is compiled per law
    EXT = aot.ext_name(law) if per_law else aot.EXT
    law_args = [law] if per_law else []
    try:
        key = aot.source_key(*law_args)
    except Exception as exc:  # noqa: BLE001 - numba not installed
        log.warning("no compiled kernel in %s.fmu (pure Python inside the FMU): %s", fmu, exc)
        return None
    base = Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache"))
    cache = base / "fmu-drill" / f"{prefix}-{key}"
    found = sorted(cache.glob(EXT + ".*"))
    if found:
        return found[0]
    env = {k: v for k, v in os.environ.items() if k != "FMU_DRILL_NO_NUMBA"}
    with tempfile.TemporaryDirectory(prefix="fmu_drill_aot_") as tmp:
        proc = subprocess.run([python or sys.executable, "-c", _AOT_CHILD, tmp, module,
                               *law_args], capture_output=True, text=True, env=env, cwd=tmp)
        files = sorted(Path(tmp).glob(EXT + ".*"))
        if proc.returncode != 0 or not files:
            err = (proc.stderr.strip().splitlines() or ["no output"])[-1]
            log.warning("numba.pycc could not compile the %s kernel (%s): %s.fmu runs the "
                        "pure-Python kernel", module.removesuffix("_aot"), err, fmu)
            return None
        cache.mkdir(parents=True, exist_ok=True)
        # the variants (an AVX2 build beside the portable one) first: the portable file
        # found by the glob above then means that the whole set is there
        for f in [*variant_files(files[0]), files[0]]:
            dst = cache / f.name
            part = cache / f".part-{os.getpid()}-{f.name}"  # not matched by the globs
            shutil.copy2(f, part)
            os.replace(part, dst)  # atomic for concurrent builds
    return dst


def variant_files(ext: Path) -> list[Path]:
    """The builds of the same kernel for other CPUs beside ``ext`` (``<module>_avx2.*``,
    :data:`fmu_drill.numerics.string_aot.EXT_AVX2`): shipped with it in the FMU, the FMU
    picks one at run time."""
    stem = ext.name.split(".", 1)[0]
    return sorted(ext.parent.glob(stem + "_avx2.*"))


def ship_kernel(ext: Path, numerics: Path) -> None:
    """Copy the compiled kernel ``ext`` and its variants into a bundle's ``numerics``."""
    for f in [ext, *variant_files(ext)]:
        shutil.copy2(f, numerics / f.name)


GUARD_SOURCE = Path(__file__).with_name("fmi2_guard.c")
LOOP_SOURCE = Path(__file__).with_name("master_loop.c")


def c_library(source: Path, prefix: str, libs: tuple[str, ...] = ()) -> tuple[Path | None, str]:
    """``source`` compiled into a shared library with the C compiler (cached per source in
    ``~/.cache/fmu-drill/<prefix>-<key>``): (its path, "") or (None, why not)."""
    src = source.read_bytes()
    key = hashlib.sha256(src).hexdigest()[:16]
    base = Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache"))
    lib = base / "fmu-drill" / f"{prefix}-{key}" / f"{source.stem}.so"
    if lib.exists():
        return lib, ""
    cc = os.environ.get("CC") or shutil.which("cc") or shutil.which("gcc")
    if cc is None:
        return None, "no C compiler"
    lib.parent.mkdir(parents=True, exist_ok=True)
    part = lib.with_name(f".part-{os.getpid()}.so")
    proc = subprocess.run([cc, "-O2", "-shared", "-fPIC", "-fvisibility=hidden", "-o", str(part),
                           str(source), *libs], capture_output=True, text=True)
    if proc.returncode != 0:
        part.unlink(missing_ok=True)
        return None, (proc.stderr.strip().splitlines() or ["no output"])[-1]
    os.replace(part, lib)
    return lib, ""


def guard_library() -> Path | None:
    """The FMI status guard compiled for this platform (cached per source), or None with a
    logged warning when no C compiler works."""
    lib, why = c_library(GUARD_SOURCE, "guard", ("-ldl", "-lpthread"))
    if lib is None and why == "no C compiler":
        log.warning("no C compiler: the FMUs are built without the FMI status guard (errors "
                    "are reported as fmi2OK or fmi2Discard, see docs/fmi.md)")
    elif lib is None:
        log.warning("the FMI status guard does not compile (%s): the FMUs are built without it",
                    why)
    return lib


def put_in_front(fmu: Path, guard: Path, name: str, core: str) -> None:
    """Put the library ``guard`` in front of the binary ``name`` inside ``fmu`` (rewritten in
    place): the binary moves to ``core``, the guard takes its name (it loads the core)."""
    tmp = fmu.with_suffix(".fmu.part")
    with zipfile.ZipFile(fmu) as zin, zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as zout:
        if name not in zin.namelist():
            raise BuildError(f"{fmu.name} has no {name}")
        for item in zin.infolist():
            data = zin.read(item)
            if item.filename == name:
                zout.writestr(core, data)
                zout.write(guard, name)
            elif item.filename != core:
                zout.writestr(item, data)
    os.replace(tmp, fmu)


def install_guard(fmu: Path, guard: Path) -> None:
    """Put ``guard`` in front of pythonfmu's Linux binary inside ``fmu`` (rewritten in place)."""
    put_in_front(fmu, guard, f"binaries/linux64/{fmu.stem}.so",
                 f"binaries/linux64/{fmu.stem}_pythonfmu.so")


def build_fmus(out_dir: str | Path = ".", names: tuple[str, ...] = tuple(SLAVES),
               python: str | None = None, compiled_kernel: bool = True,
               law: str = "rgd") -> dict[str, Path]:
    """Build the named FMUs into ``out_dir``; return {name: path of the .fmu}.

    Each FMU gets its own bundle (the closure of its slave, :func:`bundle_closures`) and its
    script rendered from the template (:func:`render_script`). compiled_kernel: ship the
    ahead-of-time compiled kernels in DrillBit.fmu and DrillString.fmu (when they can be
    built; see :func:`aot_kernel`). law: the DrillBit's bit-rock law (a name of the registry:
    a third-party law runs from the host's installation inside the FMU, numba off).
    """
    from ..physics.laws import get

    get(law)  # an unknown law: ParameterError before any work
    closures = bundle_closures(tuple(names))  # refuses an unknown FMU or a bad closure first
    out = Path(out_dir).resolve()
    out.mkdir(parents=True, exist_ok=True)
    exts = {name: aot_kernel(python, name, law) for name in names
            if compiled_kernel and name in AOT_FMUS}
    guard = guard_library()
    env = {**os.environ, "PYTHONDONTWRITEBYTECODE": "1"}
    result = {}
    with tempfile.TemporaryDirectory(prefix="fmu_drill_bundle_") as tmp:
        for name in names:
            work = Path(tmp) / name
            bundle = make_bundle(work, closures[name])
            ext = exts.get(name)
            if ext is not None:
                ship_kernel(ext, bundle / "numerics")
            script = work / SLAVES[name].script(name)
            script.write_text(render_script(name, bundle_modules(closures[name]), law),
                              encoding="utf-8")
            proc = subprocess.run([python or sys.executable, "-c", _CHILD, str(script),
                                   str(out), str(bundle)],
                                  capture_output=True, text=True, cwd=tmp, env=env)
            path = out / f"{name}.fmu"
            if proc.returncode != 0 or not path.exists():
                raise BuildError(f"building {name}.fmu failed:\n{proc.stdout}\n{proc.stderr}")
            if guard is not None:
                install_guard(path, guard)
            result[name] = path
    return result
