import os

import matplotlib

matplotlib.use("Agg")
os.environ.setdefault("MPLBACKEND", "Agg")

# The test process is a host that has both numba's JIT (the project's kernels) and pythonfmu
# FMUs loaded: the combination docs/fmi.md measured to abort at interpreter teardown now and
# then (glibc "corrupted double-linked list", after every test has run and reported). The FMUs
# themselves keep numba out, and tests/test_fmu_process.py checks fresh hosts over many
# processes; here the session leaves by os._exit with pytest's own status once the summary is
# written, so a teardown abort of this mixed host cannot turn a passing run into a failure.
_STATUS = {}


def pytest_sessionfinish(session, exitstatus):
    _STATUS["code"] = int(exitstatus)


def pytest_unconfigure(config):
    import sys

    if "code" in _STATUS and os.environ.get("FMU_DRILL_TEST_NORMAL_EXIT") != "1":
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(_STATUS["code"])
