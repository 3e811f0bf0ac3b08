"""A recorded solution of the coupled model with its Jacobians: the input record of the
coupled Floquet analyzer (:mod:`analyzers.coupled_floquet`).

It sits in numerics so that the producers of orbits (core trajectories, co-simulation records:
:func:`fmu_drill.cosim.trajectory.orbit_from_cosim`) and the analyzer that consumes them do not
import each other (docs/architecture.md: analyzers and fmi are independent).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..physics.coupled import SLIDE, VMINUS, VPLUS, DimParams

SLIP_MODES = (VPLUS, VMINUS)


@dataclass
class CoupledOrbit:
    """Nodes of a recorded solution of (8)-(11) with the Jacobians of (V), dimensionless.

    t (N,): node times; z (N, 4): (u, u', phi, phi') at the nodes (right values); A, B
    (N, 4, 4): d f/d z and d f/d z(t - tau_n) for the mode leaving each node (NaN allowed at
    event nodes: not used); tau_n (N,); mode (N,): mode leaving each node; event_node (N,):
    True where an event sits; events: times, mode_from, mode_to (arrays); source: a label.
    """

    params: DimParams
    t: np.ndarray
    z: np.ndarray
    A: np.ndarray
    B: np.ndarray
    tau_n: np.ndarray
    mode: np.ndarray
    event_node: np.ndarray
    events_t: np.ndarray
    events_from: np.ndarray
    events_to: np.ndarray
    source: str = ""
    meta: dict = field(default_factory=dict)

    def entries(self) -> np.ndarray:
        """Times of the entries into sliding (a Poincare section of the orbit)."""
        sel = np.isin(self.events_from, SLIP_MODES) & (self.events_to == SLIDE)
        return self.events_t[sel]
