import os
import pathlib

import matplotlib
import pytest

matplotlib.use("Agg")
os.environ.setdefault("MPLBACKEND", "Agg")

# The test process is a host that has both numba's JIT (the project's kernels) and pythonfmu
# FMUs loaded. It used to leave by os._exit after the summary, to mask a heap corruption seen
# once at interpreter teardown ("corrupted double-linked list"). Its cause was pythonfmu's exit
# order (a reset of its Python state after exit() had run its C++ static destructors), fixed
# in the status guard (fmu_drill/cosim/fmi2_guard.c, release_core_state; tests/
# test_fmu_process.py checks it under valgrind). The mask is gone: docs/fmi.md, "The test
# process as a host", lists the runs that showed the teardown clean without it.


PLUGIN_DIR = pathlib.Path(__file__).parent / "plugins"


def _reset_registry():
    from fmu_drill.physics.laws import registry

    registry._MANAGER = None
    registry._LAWS = None


@pytest.fixture
def third_party(tmp_path, monkeypatch):
    """The example plugin package of tests/plugins (an analyzer and the bit-rock law
    ``coulomb-viscous``) installed the way pip would (a dist-info with its entry points on
    the path), for this process and its children."""
    dist = tmp_path / "fmu_drill_example_plugin-0.1.0.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: fmu-drill-example-plugin\n"
                                   "Version: 0.1.0\n")
    (dist / "entry_points.txt").write_text(
        "[fmu_drill.analyzers]\nsimulation_period = fmu_drill_example_plugin\n\n"
        "[fmu_drill.laws]\ncoulomb-viscous = fmu_drill_example_law\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.syspath_prepend(str(PLUGIN_DIR))
    path = os.pathsep.join([str(tmp_path), str(PLUGIN_DIR), os.environ.get("PYTHONPATH", "")])
    monkeypatch.setenv("PYTHONPATH", path.rstrip(os.pathsep))
    _reset_registry()
    yield tmp_path
    _reset_registry()


# The files that take minutes each (a whole main job, a wheel built and installed, cold numba
# compiles and FMU builds in subprocesses, valgrind) are collected first: with two workers
# (pytest-xdist, the README's command: files whole to one worker, --dist loadfile) they start
# at once instead of leaving one worker with several of them at the end.
SLOW_FIRST = ("test_main_job.py", "test_wheel.py", "test_jit_nrt.py", "test_fmu_errors.py",
              "test_fmu_process.py", "test_laws.py")


def pytest_collection_modifyitems(session, config, items):
    rank = {name: i for i, name in enumerate(SLOW_FIRST)}
    items.sort(key=lambda item: rank.get(item.path.name, len(rank)))  # (stable)
