"""Hook specification of the bit-rock law plugins: every hook is declared here, once.

A law plugin is a module with a function marked ``@hookimpl`` named after the hook below,
registered under the entry-point group ``fmu_drill.laws``::

    [project.entry-points."fmu_drill.laws"]
    my_law = "my_package.my_law"

The built-in laws (``rgd``, ``velocity-weakening``) are registered exactly that way, so they
prove the interface; ``tests/plugins`` holds a third-party one. The docstring is the contract.
"""

from __future__ import annotations

PROJECT = "fmu_drill_laws"
try:
    import pluggy
except ImportError:  # pragma: no cover - an FMU in a host without pluggy: built-ins only

    def hookspec(fn):
        return fn

    hookimpl = hookspec
else:
    hookspec = pluggy.HookspecMarker(PROJECT)
    hookimpl = pluggy.HookimplMarker(PROJECT)


@hookspec
def fmu_drill_bit_laws() -> list:
    """Return the bit-rock laws this plugin provides: a list of
    :class:`~fmu_drill.physics.laws.base.BitLaw`.

    Names must be unique across all plugins (the registry refuses duplicates); they are the
    words of ``--law`` and of ``[preset] law``. Must be cheap: no computation. The law's
    ``kernel`` module defines the njit functions of
    :data:`~fmu_drill.physics.laws.base.KERNEL_FUNCTIONS` (decorated with
    ``fmu_drill.jit.njit``, so that they run as plain Python where numba is off, e.g. inside
    an FMU) and imports nothing heavier than numpy and fmu_drill's base and physics modules.
    """
