"""libcosim over an SSP file, for the tests that compare it with the fmpy master."""

from __future__ import annotations

import numpy as np


def libcosim_rows(ssp, names, n: int, h: float = 1e-3) -> np.ndarray:
    """``n`` libcosim steps of ``h`` [s] over the SSP file ``ssp``: the values of ``names``
    ((component, variable) pairs) after each step, one row per step."""
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimObserver import CosimObserver

    ex = CosimExecution.from_ssp_file(str(ssp), step_size=round(h * 1e9))
    slaves = {s.name.decode(): s.index for s in ex.slave_infos()}
    obs = CosimObserver.create_last_value()
    ex.add_observer(obs)
    refs = {k: {v.name.decode(): v.reference for v in ex.slave_variables(i)}
            for k, i in slaves.items()}
    rows = []
    for _ in range(n):
        ex.step()
        rows.append([obs.last_real_values(slaves[c], [refs[c][v]])[0] for c, v in names])
    return np.array(rows)
