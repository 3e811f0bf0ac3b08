"""Hashes of the package's sources: the keys of the compiled kernels' caches.

numba's disk cache of a function is refreshed when the function's own file changes, not when
a function it calls (in another file) does; the engine's closures carry a key made here from
every source they compile (:mod:`.stepper`), and so do the ahead-of-time kernels of the FMUs.
"""

from __future__ import annotations

import hashlib
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent  # the fmu_drill package folder


def source_key(*files: str, extra: str = "") -> str:
    """Hash (16 hex digits) of the files (paths relative to the fmu_drill package, or
    absolute; a folder means every .py below it) and of ``extra``."""
    h = hashlib.sha256(extra.encode())
    for rel in files:
        p = ROOT / rel  # (an absolute path stays as it is: a third-party law's file)
        paths = sorted(p.rglob("*.py")) if p.is_dir() else [p]
        for f in paths:
            h.update((str(f.relative_to(ROOT)) if f.is_relative_to(ROOT) else f.name).encode())
            h.update(f.read_bytes())
    return h.hexdigest()[:16]
