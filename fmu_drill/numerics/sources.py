"""Hashes of the package's sources: the keys of the compiled kernels' caches.

numba's disk cache of a function is refreshed when the function's own file changes, not when
a function it calls (in another file) does; the engine's closures carry a key made here from
every source they compile (:mod:`.stepper`), and so do the ahead-of-time kernels of the FMUs.
"""

from __future__ import annotations

from ..jit import ROOT, hash_sources

source_key = hash_sources

__all__ = ["ROOT", "source_key"]
