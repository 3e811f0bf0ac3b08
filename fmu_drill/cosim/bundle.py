"""What goes into an FMU: the import closure of its slave module, computed from the source.

An FMU carries, under ``resources/fmu_drill/``, exactly the modules of ``fmu_drill`` that its
slave module (``fmu_drill.fmu.<x>_slave``) can import: every ``import`` and ``from ... import``
of a module inside ``fmu_drill`` (relative or absolute, at module level or inside a function,
except under ``if TYPE_CHECKING:``), followed transitively, together with the ``__init__.py``
of every package on the way (Python runs them when it imports a submodule). The source is
parsed (:mod:`ast`), never imported, so the build sees function-level imports too.

A module that loads others by name at run time declares them at module level as
``BUNDLE_EXTRA = ("laws.rgd", ...)`` (names inside ``fmu_drill``, a literal tuple or list of
strings); their closures are added. (The DrillBit will load its bit-rock law through a
registry by module name: the module that owns the registry lists the built-in laws there.)

A closure that reaches a host-only package (:data:`HOST_ONLY`: the co-simulation host, the
plotting, the studies, the command line, the analyzers) is refused with :class:`BuildError`
naming the chain of imports that leads there. An absolute import of ``fmu_drill`` inside the
bundle is refused too: inside the FMU the package is imported under a private name
(docs/fmi.md, "The bundle"), where ``import fmu_drill...`` would reach the host's copy or
nothing.
"""

from __future__ import annotations

import ast
from dataclasses import dataclass, field
from pathlib import Path

import fmu_drill

ROOT = "fmu_drill"
PACKAGE = Path(fmu_drill.__file__).resolve().parent  # the source tree of fmu_drill
# packages that run in the host only: a bundle that reaches one of them is refused
HOST_ONLY = ("fmu_drill.cosim", "fmu_drill.plotting", "fmu_drill.studies", "fmu_drill.cli",
             "fmu_drill_analyzers")
EXTRA = "BUNDLE_EXTRA"  # module-level name: modules loaded by name at run time


class BuildError(RuntimeError):
    """The FMU build failed (the message carries the cause: the builder's output, or the
    import chain that leads out of what an FMU may carry)."""


@dataclass
class Closure:
    """The modules of ``fmu_drill`` an FMU carries: ``modules`` maps each module name to the
    chain of module names it was reached through (the first is the slave module)."""

    root: Path  # the folder holding the package folder fmu_drill
    modules: dict[str, tuple[str, ...]] = field(default_factory=dict)

    def files(self) -> list[Path]:
        """The source files, sorted by their path below :attr:`root`."""
        return sorted((module_file(m, self.root) for m in self.modules),
                      key=lambda p: p.relative_to(self.root).as_posix())

    def relative(self) -> list[str]:
        """The files as paths below :attr:`root` (``fmu_drill/...py``), sorted."""
        return [p.relative_to(self.root).as_posix() for p in self.files()]


def module_file(name: str, root: Path) -> Path:
    """The source file of module ``name`` below ``root`` (a package: its ``__init__.py``)."""
    base = root.joinpath(*name.split("."))
    return base / "__init__.py" if base.is_dir() else base.with_suffix(".py")


def _exists(name: str, root: Path) -> bool:
    base = root.joinpath(*name.split("."))
    return (base / "__init__.py").is_file() or base.with_suffix(".py").is_file()


def _is_package(name: str, root: Path) -> bool:
    return (root.joinpath(*name.split(".")) / "__init__.py").is_file()


def _inside(name: str, prefixes) -> bool:
    return any(name == p or name.startswith(p + ".") for p in prefixes)


def _type_checking(node: ast.If) -> bool:
    t = node.test
    return (isinstance(t, ast.Name) and t.id == "TYPE_CHECKING") or (
        isinstance(t, ast.Attribute) and t.attr == "TYPE_CHECKING")


def _import_nodes(tree: ast.AST):
    """Every Import/ImportFrom node of ``tree`` (functions included), except those under
    ``if TYPE_CHECKING:``."""
    stack = [tree]
    while stack:
        node = stack.pop()
        if isinstance(node, (ast.Import, ast.ImportFrom)):
            yield node
            continue
        if isinstance(node, ast.If) and _type_checking(node):
            stack.extend(node.orelse)
            continue
        stack.extend(ast.iter_child_nodes(node))


def _extra(tree: ast.Module, where: str) -> list[str]:
    """The names of a module-level ``BUNDLE_EXTRA = (...)``, inside fmu_drill."""
    for node in tree.body:
        targets = (node.targets if isinstance(node, ast.Assign)
                   else [node.target] if isinstance(node, ast.AnnAssign) and node.value
                   else [])
        if any(isinstance(t, ast.Name) and t.id == EXTRA for t in targets):
            try:
                names = ast.literal_eval(node.value)
            except ValueError:
                names = None
            if not isinstance(names, (tuple, list)) or not all(
                    isinstance(n, str) and n for n in names):
                raise BuildError(f"{where}: {EXTRA} must be a literal tuple of module names "
                                 f"inside {ROOT} (for example ('laws.rgd',))")
            return [f"{ROOT}.{n}" for n in names]
    return []


_IMPORTS: dict = {}
"""imports_of's results by (module, root, the file's text): a build parses each source once
per process (the parse was 0.9 s of a 1.4 s ten-second co-simulation of three FMUs)."""


def imports_of(name: str, root: Path) -> list[tuple[str, int, bool]]:
    """(module inside fmu_drill or a host-only package, line, absolute?) of every import in
    module ``name`` (ast; :data:`EXTRA` entries come with line 0)."""
    path = module_file(name, root)
    text = path.read_text(encoding="utf-8")
    key = (name, str(root), text)
    if key not in _IMPORTS:
        _IMPORTS[key] = _parse_imports(name, root, path, text)
    return list(_IMPORTS[key])


def _parse_imports(name: str, root: Path, path: Path, text: str) -> list[tuple[str, int, bool]]:
    tree = ast.parse(text, filename=str(path))
    package = name if _is_package(name, root) else name.rpartition(".")[0]
    found: list[tuple[str, int, bool]] = []
    for node in _import_nodes(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                found.append((alias.name, node.lineno, True))
            continue
        if node.level:
            parts = package.split(".")
            if node.level - 1 >= len(parts):
                raise BuildError(f"{path}:{node.lineno}: relative import beyond {ROOT}")
            base = ".".join(parts[:len(parts) - node.level + 1])
            mod = f"{base}.{node.module}" if node.module else base
        else:
            mod = node.module
        found.append((mod, node.lineno, node.level == 0))
        for alias in node.names:  # from pkg import submodule
            if alias.name != "*" and _exists(f"{mod}.{alias.name}", root):
                found.append((f"{mod}.{alias.name}", node.lineno, node.level == 0))
    found += [(m, 0, False) for m in _extra(tree, str(path))]
    return [(m, line, ab) for m, line, ab in found if _inside(m, (ROOT, *HOST_ONLY))]


def _chain(chain: tuple[str, ...], last: str, line: int) -> str:
    where = f" (line {line})" if line else f" ({EXTRA})"
    return " -> ".join((*chain, last)) + where


def closure(slave: str, root: Path | None = None) -> Closure:
    """The import closure of module ``slave`` (e.g. ``fmu_drill.fmu.drillbit_slave``) in the
    source tree below ``root`` (default: the installed fmu_drill's), with every package's
    ``__init__``; BuildError for a host-only module, an absolute import of fmu_drill or a
    module that is not in the tree."""
    root = PACKAGE.parent if root is None else Path(root)
    out = Closure(root)
    todo: list[tuple[str, tuple[str, ...]]] = [(slave, ())]
    while todo:
        name, via = todo.pop()
        parts = name.split(".")
        for k in range(1, len(parts) + 1):  # the packages on the way, then the module
            mod = ".".join(parts[:k])
            if mod in out.modules:
                continue
            if not _exists(mod, root):
                raise BuildError(f"{' -> '.join((*via, name))}: {mod} is not a module of "
                                 f"the source tree {root / ROOT}")
            chain = (*via, mod) if k == len(parts) else (*via, name, mod)
            out.modules[mod] = chain
            for dep, line, absolute in imports_of(mod, root):
                if _inside(dep, HOST_ONLY):
                    raise BuildError("the FMU bundle may not carry host-only code: "
                                     f"{_chain(chain, dep, line)} reaches "
                                     f"{next(p for p in HOST_ONLY if _inside(dep, (p,)))}")
                if absolute and line:
                    raise BuildError(f"{module_file(mod, root)}:{line} imports {dep} "
                                     "absolutely; inside the FMU the package has a private "
                                     "name, so imports within fmu_drill must be relative")
                if dep not in out.modules:
                    todo.append((dep, chain))
    return out


def closures(slaves: dict[str, str], root: Path | None = None) -> dict[str, Closure]:
    """{FMU name: closure of its slave module}."""
    return {name: closure(mod, root) for name, mod in slaves.items()}
