"""The package installs anywhere: a wheel built from the tracked files, installed into a fresh
venv (its dependencies from pip's cache or index), runs from another directory with nothing of
the source tree in reach: ``presets``, ``string modes --preset well-3km --json`` (by name and
by a path to a .toml), ``build --out DIR`` (the FMUs validate and carry their compiled
kernels) and a short ``cosim --json``, with the same numbers as the development install.

Slow by nature (a wheel build, a venv, a dependency install from the cache, a cold compile of
the FMUs' kernels in the fresh venv: a few minutes); nothing here is skipped."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import venv
import zipfile
from pathlib import Path

import pytest
from fmpy.validation import validate_fmu

ROOT = Path(__file__).resolve().parents[1]
# source folder -> import name in the wheel (pyproject.toml [tool.setuptools.package-dir])
FOLDERS = {"fmu_drill": "fmu_drill", "analyzers": "fmu_drill_analyzers",
           "models": "fmu_drill_models"}
# the files of a package folder that the wheel must carry
DATA = (".py", ".toml", ".c", ".csv", ".xsd")


def _tracked() -> list[str]:
    """The repository's tracked files (git), else every file but caches and venvs."""
    try:
        out = subprocess.run(["git", "ls-files", "-z"], cwd=ROOT, capture_output=True,
                             check=True, timeout=60).stdout.decode()
        files = [f for f in out.split("\0") if f and (ROOT / f).is_file()]
        if files:
            return files
    except (OSError, subprocess.SubprocessError):
        pass
    skip = {".git", ".venv", ".venv-test", "__pycache__", ".pytest_cache", ".ruff_cache",
            "build", "dist"}
    return [p.relative_to(ROOT).as_posix() for p in ROOT.rglob("*")
            if p.is_file() and not skip & set(p.relative_to(ROOT).parts)]


def _run(cmd, cwd, env, timeout=900) -> subprocess.CompletedProcess:
    p = subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout)
    assert p.returncode == 0, f"{' '.join(map(str, cmd))}: exit {p.returncode}\n" \
                              f"{p.stdout[-3000:]}\n{p.stderr[-3000:]}"
    return p


@pytest.fixture(scope="module")
def installed(tmp_path_factory):
    """(venv's bin folder, a working folder outside the source tree, environment, wheel)."""
    tmp = tmp_path_factory.mktemp("wheel")
    src = tmp / "src"  # a copy of the tracked files: the build writes nothing into the tree
    files = _tracked()
    for rel in files:
        (src / rel).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(ROOT / rel, src / rel)
    env = {k: v for k, v in os.environ.items()
           if k not in ("PYTHONPATH", "FMU_DRILL_MODELS", "FMU_DRILL_NO_NUMBA", "VIRTUAL_ENV")}
    env["XDG_CACHE_HOME"] = str(tmp / "cache")  # nothing built by the development install
    env.setdefault("PIP_DISABLE_PIP_VERSION_CHECK", "1")
    _run([sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w", str(tmp / "dist"),
          str(src)], tmp, env)
    (wheel,) = (tmp / "dist").glob("fmu_drill-*.whl")
    venv.create(tmp / "venv", with_pip=True)
    bindir = tmp / "venv" / "bin"
    _run([str(bindir / "python"), "-m", "pip", "install", "-q", str(wheel)], tmp, env,
         timeout=1500)
    work = tmp / "elsewhere"
    work.mkdir()
    env["PATH"] = f"{bindir}{os.pathsep}{env.get('PATH', '')}"
    return bindir, work, env, wheel, files


def test_the_wheel_carries_every_package_folder_and_its_data(installed):
    _, _, _, wheel, files = installed
    with zipfile.ZipFile(wheel) as z:
        names = set(z.namelist())
    missing = []
    for rel in files:
        top, _, rest = rel.partition("/")
        if top in FOLDERS and rel.endswith(DATA) and rest:
            if "/" in rest or rest.endswith(DATA):
                target = f"{FOLDERS[top]}/{rest}"
                if target not in names:
                    missing.append(target)
    assert not missing, missing
    # every package folder of the tree (a folder with an __init__.py) is in the wheel
    packages = {Path(r).parent.as_posix() for r in files if r.endswith("/__init__.py")
                and r.split("/")[0] in FOLDERS}
    for pkg in packages:
        top, _, rest = pkg.partition("/")
        assert f"{FOLDERS[top]}/{rest + '/' if rest else ''}__init__.py" in names, pkg
    for data in ("fmu_drill_models/presets/field.toml",
                 "fmu_drill_models/presets/strings/well-3km.toml",
                 "fmu_drill_models/fmu_slave_template.py", "fmu_drill/cosim/fmi2_guard.c",
                 "fmu_drill/cosim/master_loop.c", "fmu_drill/cosim/ssp_xsd/LICENSE.txt",
                 "fmu_drill/cosim/ssp_xsd/1.0.1/SystemStructureDescription.xsd"):
        assert data in names, data


def test_installed_commands_run_from_another_directory(installed, tmp_path):
    bindir, work, env, _, _ = installed
    exe = str(bindir / "fmu-drill")
    # the package is the installed one, not the source tree
    where = _run([str(bindir / "python"), "-c", "import fmu_drill, fmu_drill_models, "
                  "fmu_drill_analyzers as a; print(fmu_drill.__file__, a.__file__)"],
                 work, env).stdout
    assert str(ROOT) not in where and "site-packages" in where, where

    out = _run([exe, "presets"], work, env).stdout
    for name in sorted(p.stem for p in (ROOT / "models/presets").glob("*.toml")):
        assert name in out, (name, out)
    assert "well-3km" in out, out

    dev = subprocess.run([sys.executable, "-m", "fmu_drill", "string", "modes", "--preset",
                          "well-3km", "--json"], capture_output=True, text=True, cwd=ROOT,
                         timeout=300)
    assert dev.returncode == 0, dev.stderr[-2000:]
    modes = json.loads(_run([exe, "string", "modes", "--preset", "well-3km", "--json"],
                            work, env).stdout)
    assert modes == json.loads(dev.stdout)
    own = work / "my-well.toml"  # a preset given as a path to a .toml
    shutil.copy2(ROOT / "models/presets/strings/well-3km.toml", own)
    by_path = json.loads(_run([exe, "string", "modes", "--preset", str(own), "--json"],
                              work, env).stdout)
    assert by_path["frequencies_hz"] == modes["frequencies_hz"]

    built = work / "fmus"
    _run([exe, "build", "--out", str(built)], work, env)
    for name in ("DrillBit", "TopDrive", "DrillString"):
        assert validate_fmu(str(built / f"{name}.fmu")) == [], name
    for name, ext in (("DrillBit", "_coupled_aot_ext"), ("DrillString", "_string_aot_ext")):
        with zipfile.ZipFile(built / f"{name}.fmu") as z:
            assert [n for n in z.namelist() if ext in n], f"{name}.fmu has no compiled kernel"

    cosim = json.loads(_run([exe, "cosim", "--t-end", "0.5", "--json"], work, env).stdout)
    assert cosim["steps"] == 500
    ref = subprocess.run([sys.executable, "-m", "fmu_drill", "cosim", "--t-end", "0.5",
                          "--json"], capture_output=True, text=True, cwd=ROOT, timeout=600)
    assert ref.returncode == 0, ref.stderr[-2000:]
    ref = json.loads(ref.stdout)
    for key in ("ssi", "stick_fraction", "rop", "mse"):
        assert cosim[key] == pytest.approx(ref[key], rel=1e-12, abs=0.0), key


def test_installed_package_checks_ssp_files_against_its_schemas(installed):
    """The SSP schemas are package data: from the wheel, a file the package writes validates
    and a user's schema violation is one line naming the element, exit 2 (issue 18, item 3)."""
    bindir, work, env, _, _ = installed
    check = ("from fmu_drill.cosim.ssp import system_description as d; "
             "from fmu_drill.cosim.ssp_schema import first_violation as v, schema_dir; "
             "print(schema_dir()); assert v(d({'topdrive': {'J': 2.0}}, 1.0).encode()) is None")
    where = _run([str(bindir / "python"), "-c", check], work, env).stdout
    assert str(ROOT) not in where and "site-packages" in where, where
    bad = work / "bad.ssp"
    from fmu_drill.cosim.ssp import system_description

    with zipfile.ZipFile(bad, "w") as z:
        z.writestr("SystemStructure.ssd", system_description({}, 1.0).replace(
            'kind="output"', 'kind="outpt"', 1))
    p = subprocess.run([str(bindir / "fmu-drill"), "cosim", "--ssp", str(bad)], cwd=work,
                       env=env, capture_output=True, text=True, timeout=300)
    assert p.returncode == 2 and len(p.stderr.strip().splitlines()) == 1, p.stderr
    assert "element ssd:Connector" in p.stderr and "Traceback" not in p.stderr, p.stderr
