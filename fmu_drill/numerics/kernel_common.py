"""Pieces shared by the axial and the coupled kernels (numba-compiled, plain-int constants).

* :func:`compact_rows`: history compaction (drop the nodes no delayed value can reach any
  more, shifting the rest of the dense history to the front of the buffers);
* :func:`zeno_tick` with ``ZENO_LIMIT``: the Zeno guard (events at the same node in a row).

The RK4 steps and the breaking-point queues stay in each kernel (docs/architecture.md, "What
the kernels share"): the axial step advances w1 by the exact integral of (27) over the Hermite
interpolants (the discrete invariant), the coupled step solves the state-dependent delay at
every stage; the axial queue holds times, the coupled one phases with an eviction rule.
"""

from __future__ import annotations

from ..jit import njit

ZENO_LIMIT = 20  # events at one node in a row before the integration stops (status Zeno)


@njit
def compact_rows(HT, HY, HFM, HFP, k, n):
    """Move history rows [k, n) to [0, n - k) in place (all columns); return n - k."""
    m = n - k
    nc = HY.shape[1]
    for i in range(m):
        HT[i] = HT[k + i]
        for c in range(nc):
            HY[i, c] = HY[k + i, c]
            HFM[i, c] = HFM[k + i, c]
            HFP[i, c] = HFP[k + i, c]
    return m


@njit
def zeno_tick(S, i):
    """Count one more event at the current node in ``S[i]``; True when past ``ZENO_LIMIT``."""
    S[i] += 1
    return S[i] > ZENO_LIMIT
