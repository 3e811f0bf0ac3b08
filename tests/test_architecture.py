"""The layer order of docs/architecture.md holds: import-linter's contracts in pyproject.toml
(layers, analyzers independent of fmu_drill.fmi, nothing imports the CLI) are all kept."""

from __future__ import annotations

import ast
import os
import pathlib
import subprocess
import sys

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]


def test_import_contracts_are_kept():
    exe = pathlib.Path(sys.executable).with_name("lint-imports")
    if not exe.exists():
        pytest.fail(f"{exe} missing: install the test extra (pip install -e '.[test]')")
    r = subprocess.run([str(exe), "--no-cache"], cwd=ROOT, capture_output=True, text=True,
                       env={**os.environ, "FMU_DRILL_NO_NUMBA": "1"}, timeout=300)
    assert r.returncode == 0, r.stdout[-4000:] + r.stderr[-2000:]
    assert "0 broken" in r.stdout


def test_no_private_names_imported_across_packages():
    """``from pkg.mod import _name`` only within one package (a module's own helpers)."""
    bad = []
    for f in sorted([*ROOT.glob("fmu_drill/**/*.py"), *ROOT.glob("analyzers/**/*.py")]):
        rel = f.relative_to(ROOT)
        pkg = rel.parts[:-1]
        for node in ast.walk(ast.parse(f.read_text())):
            if not isinstance(node, ast.ImportFrom) or node.module is None:
                continue
            if node.level:  # relative: resolve against this package
                base = list(pkg[:len(pkg) - node.level + 1])
                target = tuple(base + node.module.split("."))
            else:
                target = tuple(node.module.split("."))
            for a in node.names:
                if a.name.startswith("_") and not a.name.startswith("__"):
                    if target[:len(pkg)] != pkg or len(target) < len(pkg):
                        bad.append(f"{rel}:{node.lineno} imports {a.name} from "
                                   f"{'.'.join(target)}")
    assert not bad, "\n".join(bad)


MAX_LINES = 600


def test_no_source_module_over_600_lines():
    """Sizes a reader can hold (docs/architecture.md): no module of the package or the
    analyzers above 600 lines."""
    long = {str(f.relative_to(ROOT)): n
            for f in sorted([*ROOT.glob("fmu_drill/**/*.py"), *ROOT.glob("analyzers/**/*.py")])
            if (n := len(f.read_text(encoding="utf-8").splitlines())) > MAX_LINES}
    assert not long, long


def test_ruff_is_clean_with_the_complexity_limit():
    """``ruff check`` (pyproject.toml: C901 at most 15, the innermost kernel loops excepted by
    a marked noqa) passes on the whole tree."""
    import tomllib

    cfg = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["ruff"]["lint"]
    assert "C901" in cfg["select"] and cfg["mccabe"]["max-complexity"] == 15
    exe = pathlib.Path(sys.executable).with_name("ruff")
    if not exe.exists():
        pytest.fail(f"{exe} missing: install the test extra (pip install -e '.[test]')")
    r = subprocess.run([str(exe), "check", "--no-cache", "."], cwd=ROOT, capture_output=True,
                       text=True, timeout=300)
    assert r.returncode == 0, r.stdout[-4000:]
    marked = [line for f in ROOT.glob("fmu_drill/**/*.py")
              for line in f.read_text(encoding="utf-8").splitlines() if "noqa: C901" in line]
    assert all(" - " in line for line in marked), marked  # each with its reason
    assert len(marked) <= 3, marked
