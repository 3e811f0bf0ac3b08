import os

import matplotlib

matplotlib.use("Agg")
os.environ.setdefault("MPLBACKEND", "Agg")

# The test process is a host that has both numba's JIT (the project's kernels) and pythonfmu
# FMUs loaded. It used to leave by os._exit after the summary, to mask a heap corruption seen
# once at interpreter teardown ("corrupted double-linked list"). Its cause was pythonfmu's exit
# order (a reset of its Python state after exit() had run its C++ static destructors), fixed
# in the status guard (fmu_drill/cosim/fmi2_guard.c, release_core_state; tests/
# test_fmu_process.py checks it under valgrind). The mask is gone: docs/fmi.md, "The test
# process as a host", lists the runs that showed the teardown clean without it.
