"""numba's disk cache and the package's kernel key (fmu_drill/jit.py).

numba refreshes a cached function when its own file changes, not when a constant it imports
from another file does. A law plugin takes its parameter slots from fmu_drill; after an
upgrade of fmu_drill (its slots moved) a plugin compiled before would run stale code with the
old slots, silently. Every function compiled through ``fmu_drill.jit`` is cached under a name
that carries the hash of the package's kernel sources, so a changed package compiles afresh.
"""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap

import pytest

from fmu_drill import jit

pytestmark = pytest.mark.skipif(not jit.ENABLED, reason="numba is not installed")

USER = textwrap.dedent("""
    import sys
    from fmu_drill import jit
    if sys.argv[1] != "-":
        jit._KEY[:] = [sys.argv[1]]  # the package's sources, as hashed
    from plugin import f
    print(f())
""")


def _run(tmp_path, key: str, slot: int) -> int:
    (tmp_path / "dep.py").write_text(f"SLOT = {slot}\n")  # the package's constant
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "cache"),
           "PYTHONPATH": os.pathsep.join([str(tmp_path), os.environ.get("PYTHONPATH", "")])}
    env.pop("FMU_DRILL_NO_NUMBA", None)
    r = subprocess.run([sys.executable, "-c", USER, key], capture_output=True, text=True,
                       env=env, cwd=tmp_path, timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    return int(r.stdout.split()[-1])


@pytest.fixture
def plugin(tmp_path):
    (tmp_path / "plugin.py").write_text(textwrap.dedent("""
        from dep import SLOT
        from fmu_drill.jit import njit

        @njit
        def f():
            return SLOT
    """))
    return tmp_path


def test_a_changed_package_compiles_the_plugin_afresh(plugin):
    assert _run(plugin, "k1", 15) == 15
    assert _run(plugin, "k1", 15) == 15  # from the cache
    assert _run(plugin, "k2", 16) == 16  # the package changed: its key with it


def test_the_key_is_what_refreshes_the_cache(plugin):
    """The same change under the same key: numba's cache runs the stale constant (why the
    key is needed)."""
    assert _run(plugin, "k1", 15) == 15
    assert _run(plugin, "k1", 16) == 15


def test_kernel_key_hashes_every_kernel_source(tmp_path):
    a = tmp_path / "a.py"
    a.write_text("X = 1\n")
    k1 = jit.hash_sources(str(a))
    a.write_text("X = 2\n")
    assert jit.hash_sources(str(a)) != k1
    assert len(jit.kernel_key()) == 16
    assert {"physics", "numerics"} <= set(jit.KERNEL_SOURCES)


def test_compiled_kernels_carry_the_key():
    from fmu_drill.physics.laws import rgd

    assert rgd.accelerations.py_func.__qualname__.endswith("__k" + jit.kernel_key())
