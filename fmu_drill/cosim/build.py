"""Build DrillBit.fmu, TopDrive.fmu and DrillString.fmu from the definitions in ``models/``.

Each FMU carries, as resources, pythonfmu's runtime and the parts of ``fmu_drill`` its slave
needs (``BUNDLE``: no CLI, plotting or studies, hence no matplotlib), imported inside the FMU
under a private package name with numba disabled, so it runs in any Python host that has numpy
and scipy. The build runs in a fresh interpreter: pythonfmu's builder imports the slave script,
and a host that has imported a module of that name would clash with the FMU (FMI-NOTES.md).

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
import re
import shutil
import subprocess
import sys
import tempfile
import zipfile
from pathlib import Path

import fmu_drill

from ..physics.coupled import models_dir

PACKAGE = Path(fmu_drill.__file__).resolve().parent
MODELS = models_dir()  # the FMU definitions (package data fmu_drill_models)
SCRIPTS = {"DrillBit": "fmu_drill_drillbit_slave.py", "TopDrive": "fmu_drill_topdrive_slave.py",
           "DrillString": "fmu_drill_drillstring_slave.py"}
BUNDLE = ("__init__.py", "errors.py", "jit.py", "ranges.py", "jsonutil.py", "numerics", "physics",
          "fmu")
HOST_ONLY = ()  # (the host's modules live in fmu_drill.cosim, which is not bundled)
_ABSOLUTE = re.compile(r"^(from|import)\s+fmu_drill\b", re.M)  # module-level imports
# FMUs that carry a kernel compiled ahead of time: FMU -> (module in numerics, cache prefix)
AOT_FMUS = {"DrillBit": ("coupled_aot", "aot"), "DrillString": ("string_aot", "aot-string")}
log = logging.getLogger(__name__)


class BuildError(RuntimeError):
    """The FMU build failed (the message carries the builder's output)."""


def make_bundle(dest: Path) -> Path:
    """Copy the bundled part of fmu_drill into ``dest/fmu_drill``; refuse absolute imports.

    Inside the FMU the package has a private name, so every module-level import within it must
    be relative (a function-level absolute import is allowed only where the FMU never calls it).
    """
    root = dest / "fmu_drill"
    root.mkdir(parents=True)
    for name in BUNDLE:
        src = PACKAGE / name
        if not src.exists():
            continue
        if src.is_dir():
            shutil.copytree(src, root / name,
                            ignore=shutil.ignore_patterns("__pycache__", "*.pyc", "*.nb[ic]",
                                                          "*.c", *HOST_ONLY))
        else:
            shutil.copy2(src, root / name)
    for f in root.rglob("*.py"):
        if _ABSOLUTE.search(f.read_text()):
            raise BuildError(f"{f.relative_to(dest)} imports fmu_drill absolutely; the FMU "
                             "bundle needs relative imports")
    return root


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
print(mod.compile_extension(sys.argv[1]))
"""


def aot_kernel(python: str | None = None, fmu: str = "DrillBit") -> Path | None:
    """The ahead-of-time compiled kernel of ``fmu`` (:data:`AOT_FMUS`) for this platform
    (built once per kernel source, in a fresh interpreter with numba enabled), or None with a
    logged warning."""
    import importlib

    module, prefix = AOT_FMUS[fmu]
    aot = importlib.import_module(f"{__package__.rsplit('.', 1)[0]}.numerics.{module}")
    EXT = aot.ext_name() if hasattr(aot, "ext_name") else aot.EXT
    try:
        key = aot.source_key()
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
        proc = subprocess.run([python or sys.executable, "-c", _AOT_CHILD, tmp, module],
                              capture_output=True, text=True, env=env, cwd=tmp)
        files = sorted(Path(tmp).glob(EXT + ".*"))
        if proc.returncode != 0 or not files:
            err = (proc.stderr.strip().splitlines() or ["no output"])[-1]
            log.warning("numba.pycc could not compile the %s kernel (%s): %s.fmu runs the "
                        "pure-Python kernel", module.removesuffix("_aot"), err, fmu)
            return None
        cache.mkdir(parents=True, exist_ok=True)
        dst = cache / files[0].name
        part = cache / f".part-{os.getpid()}-{files[0].name}"  # not matched by the glob above
        shutil.copy2(files[0], part)
        os.replace(part, dst)  # atomic for concurrent builds
    return dst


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


def install_guard(fmu: Path, guard: Path) -> None:
    """Put ``guard`` in front of pythonfmu's Linux binary inside ``fmu`` (rewritten in place)."""
    name = f"binaries/linux64/{fmu.stem}.so"
    core = f"binaries/linux64/{fmu.stem}_pythonfmu.so"
    tmp = fmu.with_suffix(".fmu.part")
    with zipfile.ZipFile(fmu) as zin, zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as zout:
        names = zin.namelist()
        if name not in names:
            raise BuildError(f"{fmu.name} has no {name}")
        for item in zin.infolist():
            data = zin.read(item)
            if item.filename == name:
                zout.writestr(core, data)
                zout.write(guard, name)
            elif item.filename != core:
                zout.writestr(item, data)
    os.replace(tmp, fmu)


def build_fmus(out_dir: str | Path = ".", names: tuple[str, ...] = tuple(SCRIPTS),
               python: str | None = None, compiled_kernel: bool = True) -> dict[str, Path]:
    """Build the named FMUs into ``out_dir``; return {name: path of the .fmu}.

    compiled_kernel: ship the ahead-of-time compiled kernels in DrillBit.fmu and
    DrillString.fmu (when they can be built; see :func:`aot_kernel`).
    """
    out = Path(out_dir).resolve()
    out.mkdir(parents=True, exist_ok=True)
    result = {}
    with tempfile.TemporaryDirectory(prefix="fmu_drill_bundle_") as tmp:
        bundle = make_bundle(Path(tmp))
        for name in names:
            if name not in SCRIPTS:
                raise ValueError(f"unknown FMU {name!r}: one of {', '.join(SCRIPTS)}")
        exts = {name: aot_kernel(python, name) for name in names
                if compiled_kernel and name in AOT_FMUS}
        guard = guard_library()
        for name in names:
            for old in (bundle / "numerics").glob("_*_aot_ext*"):
                old.unlink()
            ext = exts.get(name)
            if ext is not None:
                shutil.copy2(ext, bundle / "numerics" / ext.name)
            proc = subprocess.run([python or sys.executable, "-c", _CHILD,
                                   str(MODELS / SCRIPTS[name]), str(out), str(bundle)],
                                  capture_output=True, text=True, cwd=tmp)
            path = out / f"{name}.fmu"
            if proc.returncode != 0 or not path.exists():
                raise BuildError(f"building {name}.fmu failed:\n{proc.stdout}\n{proc.stderr}")
            if guard is not None:
                install_guard(path, guard)
            result[name] = path
    return result
