"""The FMU bundle is the import closure of each slave (fmu_drill.cosim.bundle), the scripts come
from one template, and the cache key hashes the bundled files.

The closure is checked against an independent computation: the standard library's
``modulefinder`` (which scans the compiled bytecode of every function, not the syntax tree)."""

from __future__ import annotations

import modulefinder
import shutil
import textwrap
import zipfile
from pathlib import Path

import pytest
from test_fmu_build import built_fmus

import fmu_drill
from fmu_drill.cosim import build, bundle, system
from fmu_drill.physics.coupled import models_dir

ROOT = Path(fmu_drill.__file__).resolve().parent.parent
HOST_ONLY_DIRS = ("cosim", "plotting", "studies", "cli")


class _InsideOnly(modulefinder.ModuleFinder):
    """modulefinder that follows fmu_drill only (numpy, pythonfmu, ... are not followed)."""

    def find_module(self, name, path, parent=None):
        if parent is None and path is None and name != "fmu_drill":
            raise ImportError(name)
        return super().find_module(name, path, parent)


def independent_closure(module: str) -> list[str]:
    finder = _InsideOnly(path=[str(ROOT)])
    finder.import_hook(module)
    # modules a slave loads by name (BUNDLE_EXTRA): read from the imported module
    for m in list(finder.modules):
        mod = __import__(m, fromlist=["_"])
        for extra in getattr(mod, "BUNDLE_EXTRA", ()):
            finder.import_hook(f"fmu_drill.{extra}")
    return sorted(Path(m.__file__).resolve().relative_to(ROOT).as_posix()
                  for m in finder.modules.values() if m.__file__)


@pytest.fixture(scope="module")
def fmus(tmp_path_factory):
    return built_fmus(tmp_path_factory)


def _bundled(fmu: Path) -> list[str]:
    with zipfile.ZipFile(fmu) as z:
        return sorted(n.removeprefix("resources/") for n in z.namelist()
                      if n.startswith("resources/fmu_drill/") and n.endswith(".py"))


@pytest.mark.parametrize("name", list(build.SLAVES))
def test_each_fmu_carries_exactly_the_import_closure_of_its_slave(fmus, name):
    module = f"fmu_drill.fmu.{build.SLAVES[name].module}"
    expected = independent_closure(module)
    assert f"fmu_drill/fmu/{build.SLAVES[name].module}.py" in expected
    assert "fmu_drill/__init__.py" in expected and "fmu_drill/jit.py" in expected
    assert _bundled(fmus[name]) == expected
    assert build.bundle_closures((name,))[name].relative() == expected


def test_no_fmu_carries_host_only_code(fmus):
    for name, path in fmus.items():
        with zipfile.ZipFile(path) as z:
            names = z.namelist()
        bad = [n for n in names if n.startswith(tuple(f"resources/fmu_drill/{d}/"
                                                      for d in HOST_ONLY_DIRS))
               or "fmu_drill_analyzers" in n or "matplotlib" in n]
        assert not bad, (name, bad)
    # the TopDrive needs no numerics at all: the closure is not a folder list
    assert not [n for n in _bundled(fmus["TopDrive"]) if n.startswith("fmu_drill/numerics/")]


def test_each_fmu_script_is_the_template_rendered_with_its_own_names(fmus):
    from fmu_drill.cosim.build3 import TEMPLATE3  # the FMI 3.0 scripts' (tests/test_fmi3.py)

    assert sorted(p.name for p in models_dir().glob("*.py")) == sorted(
        ["__init__.py", build.TEMPLATE, TEMPLATE3])
    seen = set()
    for name, path in fmus.items():
        spec = build.SLAVES[name]
        with zipfile.ZipFile(path) as z:
            module = z.read("resources/slavemodule.txt").decode()
            script = z.read(f"resources/{module}.py").decode()
        assert module == spec.script(name).removesuffix(".py")
        assert script == build.render_script(name)
        assert "__fmu_" not in script
        assert f'_RUNTIME = "{spec.runtime(name)}"' in script
        assert f"class {name}(_slave_base()):" in script
        assert f'if "{name}" in globals():' in script  # the class of the first import reused
        seen.add((module, spec.runtime(name)))
    assert len({m for m, _ in seen}) == len({r for _, r in seen}) == len(fmus) == len(build.SLAVES)


def _tree(tmp_path: Path, files: dict[str, str]) -> Path:
    for rel, text in {"fmu_drill/__init__.py": "", "fmu_drill/fmu/__init__.py": "",
                      "fmu_drill/numerics/__init__.py": "", **files}.items():
        p = tmp_path / rel
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_text(textwrap.dedent(text))
    return tmp_path


def test_a_closure_that_reaches_host_only_code_is_refused_with_its_import_chain(tmp_path):
    root = _tree(tmp_path, {
        "fmu_drill/fmu/x_slave.py": "from ..numerics import a\n",
        "fmu_drill/numerics/a.py": "def f():\n    from ..plotting import axial\n",
        "fmu_drill/plotting/__init__.py": "", "fmu_drill/plotting/axial.py": ""})
    with pytest.raises(bundle.BuildError) as e:
        bundle.closure("fmu_drill.fmu.x_slave", root)
    msg = str(e.value)
    assert ("fmu_drill.fmu.x_slave -> fmu_drill.numerics.a -> fmu_drill.plotting (line 2) "
            "reaches fmu_drill.plotting") in msg, msg
    for host in ("from fmu_drill_analyzers import manager", "from ..cosim import master",
                 "import fmu_drill.cli"):
        (root / "fmu_drill/numerics/a.py").write_text(host + "\n")
        with pytest.raises(bundle.BuildError, match="may not carry host-only code"):
            bundle.closure("fmu_drill.fmu.x_slave", root)


def test_absolute_imports_inside_the_bundle_are_refused(tmp_path):
    root = _tree(tmp_path, {"fmu_drill/fmu/x_slave.py": "def f():\n    import fmu_drill.jit\n",
                            "fmu_drill/jit.py": ""})
    with pytest.raises(bundle.BuildError, match=r"x_slave.py:2 imports fmu_drill.jit "
                                                r"absolutely"):
        bundle.closure("fmu_drill.fmu.x_slave", root)


def test_bundle_extra_adds_the_closures_of_modules_loaded_by_name(tmp_path):
    root = _tree(tmp_path, {
        "fmu_drill/fmu/x_slave.py": """
            from typing import TYPE_CHECKING
            from .. import ranges
            BUNDLE_EXTRA = ("laws.rgd",)
            if TYPE_CHECKING:
                from ..plotting import axial   # typing only: never imported
            """,
        "fmu_drill/ranges.py": "from .errors import ParameterError\n",
        "fmu_drill/errors.py": "",
        "fmu_drill/laws/__init__.py": "",
        "fmu_drill/laws/rgd.py": "from ..numerics.law_common import g\n",
        "fmu_drill/numerics/law_common.py": "import math\n",
        "fmu_drill/numerics/unused.py": "",
        "fmu_drill/plotting/__init__.py": "", "fmu_drill/plotting/axial.py": ""})
    c = bundle.closure("fmu_drill.fmu.x_slave", root)
    assert c.relative() == ["fmu_drill/__init__.py", "fmu_drill/errors.py",
                            "fmu_drill/fmu/__init__.py", "fmu_drill/fmu/x_slave.py",
                            "fmu_drill/laws/__init__.py", "fmu_drill/laws/rgd.py",
                            "fmu_drill/numerics/__init__.py",
                            "fmu_drill/numerics/law_common.py", "fmu_drill/ranges.py"]
    assert c.modules["fmu_drill.numerics.law_common"] == (
        "fmu_drill.fmu.x_slave", "fmu_drill.laws.rgd", "fmu_drill.numerics.law_common")
    (root / "fmu_drill/fmu/x_slave.py").write_text("BUNDLE_EXTRA = ('laws.nosuch',)\n")
    with pytest.raises(bundle.BuildError, match="laws.nosuch is not a module"):
        bundle.closure("fmu_drill.fmu.x_slave", root)
    (root / "fmu_drill/fmu/x_slave.py").write_text("BUNDLE_EXTRA = [f'{1}']\n")
    with pytest.raises(bundle.BuildError, match="must be a literal tuple"):
        bundle.closure("fmu_drill.fmu.x_slave", root)


def test_the_cache_key_hashes_the_bundled_files_and_only_those(tmp_path, monkeypatch):
    copy = tmp_path / "src"
    shutil.copytree(ROOT / "fmu_drill", copy / "fmu_drill",
                    ignore=shutil.ignore_patterns("__pycache__", "*.nb[ic]"))
    monkeypatch.setattr(bundle, "PACKAGE", copy / "fmu_drill")
    key = system.source_digest()
    assert key == system.source_digest()  # deterministic
    outside = copy / "fmu_drill/plotting/axial.py"  # in no FMU
    outside.write_text(outside.read_text() + "\n# changed\n")
    assert system.source_digest() == key
    inside = copy / "fmu_drill/physics/topdrive.py"  # in TopDrive.fmu and DrillString.fmu
    inside.write_text(inside.read_text() + "\n# changed\n")
    assert system.source_digest() != key


def test_a_broken_template_stops_the_build(tmp_path, monkeypatch):
    good = build.template_path().read_text()
    bad = tmp_path / build.TEMPLATE
    monkeypatch.setattr(build, "template_path", lambda: bad)
    bad.write_text(good.replace("__fmu_runtime__", "_fixed_name"))
    with pytest.raises(bundle.BuildError, match="placeholder __fmu_runtime__ missing"):
        build.render_script("TopDrive")
    bad.write_text(good + "\n# __fmu_nosuch__\n")
    with pytest.raises(bundle.BuildError, match="unknown placeholder near '__fmu_nosuch__"):
        build.render_script("TopDrive")
    bad.write_text(good.replace("def _slave_base():", "def _slave_base(:"))
    with pytest.raises(SyntaxError):
        build.render_script("TopDrive")


def test_a_changed_source_is_parsed_afresh_within_one_process(tmp_path):
    """imports_of keeps each module's imports by its text (a build parses once per process):
    an edit of the same length, written within the same clock tick, is still seen."""
    root = _tree(tmp_path, {"fmu_drill/fmu/x_slave.py": "from ..numerics import a\n",
                            "fmu_drill/numerics/a.py": "", "fmu_drill/numerics/b.py": ""})
    assert "fmu_drill.numerics.a" in bundle.closure("fmu_drill.fmu.x_slave", root).modules
    (root / "fmu_drill/fmu/x_slave.py").write_text("from ..numerics import b\n")
    mods = bundle.closure("fmu_drill.fmu.x_slave", root).modules
    assert "fmu_drill.numerics.b" in mods and "fmu_drill.numerics.a" not in mods
