"""A co-simulation record of the DrillBit FMU as the input of the coupled Floquet analyzer.

The master records, at every communication point, the DrillBit outputs (SI) and its exported
Jacobian J_A_i_j, J_B_i_j (x = (phi_bit, omega_bit, depth, rop)), t_n, ``mode`` and the
time of the last event ``t_event`` with the event counter ``n_events``. This module maps them
to the dimensionless coupled model (MODEL.md section 2, the inverse of the facade's scaling in
:mod:`fmu_drill.numerics.drillbit_model`)::

    tau = t/t*,  u = (U - V0 t)/L*,  u' = (U' - V0) t*/L*,
    phi = Phi - (Omega0 t - T0/C),  phi' = Phi' t* - omega0,  tau_n = t_n/t*,
    A_z[o_i, o_j] = J_A[i, j] t* s_j/s_i   (o = (2, 3, 0, 1), s = (1, 1/t*, L*, L*/t*))

(likewise B), and inserts a node at each event time (no Jacobian there: the analyzer holds
the neighbouring node of the same mode). With the communication step equal to the internal
step h, the nodes are those of the core integrator (the global grid k h plus the events).
"""

from __future__ import annotations

import numpy as np

from ..errors import ParameterError
from ..numerics.coupled_orbit import CoupledOrbit
from ..physics.coupled import SIParams

ORDER = (2, 3, 0, 1)  # x index i -> z index (z = (u, u', phi, phi'))


def jacobian_to_dimensionless(J: np.ndarray, p: SIParams) -> np.ndarray:
    """(..., 4, 4) SI Jacobians in x = (Phi, Phi', U, U') -> dimensionless in z."""
    ts, L = p.t_star, p.L_star
    s = np.array([1.0, 1.0 / ts, L, L / ts])
    out = np.empty_like(J)
    o = list(ORDER)
    out[..., np.array(o)[:, None], np.array(o)[None, :]] = J * ts * s[None, :] / s[:, None]
    return out


def orbit_from_cosim(res, params: SIParams, instance: str = "drillbit"):
    """:class:`~fmu_drill.numerics.coupled_orbit.CoupledOrbit` of the DrillBit outputs in ``res`` (a
    :class:`~fmu_drill.cosim.master.CosimResult`) at the SI parameters ``params``.

    The top speed must have been constant (= Omega0): the orbit is then one of the autonomous
    coupled model with phi_top = 0. At most one event per communication step (else the step
    is too long: ParameterError).
    """
    p, d = params, params.to_dimensionless()
    ts, L = p.t_star, p.L_star

    def col(name):
        key = f"{instance}.{name}"
        if key not in res.data:
            raise ParameterError("record", key, "a recorded DrillBit output (record the "
                                 "outputs, J_A_i_j, J_B_i_j, t_n, mode, t_event, n_events)")
        return np.asarray(res.data[key], dtype=float)

    t_si = np.asarray(res.t, dtype=float)
    om_top = col("phi_top")
    drift = np.ptp(om_top - p.Omega0 * t_si)
    if drift > 1e-9 * (1.0 + np.abs(om_top).max()):
        raise ParameterError("omega_top", f"top angle drifts by {drift:.3g} rad",
                             "a constant top speed equal to Omega0")
    z = np.column_stack([(col("depth") - p.V0 * t_si) / L, (col("rop") - p.V0) * ts / L,
                         col("phi_bit") - (p.Omega0 * t_si - p.T0 / p.C),
                         col("omega_bit") * ts - d.omega0])
    JA = np.stack([[col(f"J_A_{i}_{j}") for j in range(4)] for i in range(4)]).transpose(2, 0, 1)
    JB = np.stack([[col(f"J_B_{i}_{j}") for j in range(4)] for i in range(4)]).transpose(2, 0, 1)
    A, B = jacobian_to_dimensionless(JA, p), jacobian_to_dimensionless(JB, p)
    tau_n = col("t_n") / ts
    mode = np.rint(col("mode")).astype(int)
    nev = np.rint(col("n_events")).astype(int)
    t_ev = col("t_event") / ts
    t = t_si / ts
    jumps = np.diff(nev)
    if np.any(jumps > 1):
        k = int(np.flatnonzero(jumps > 1)[0])
        raise ParameterError("step", res.step, f"a communication step with at most one event "
                             f"({jumps[k]} events in the step ending at t = {t_si[k + 1]:.9g} s)")
    ks = np.flatnonzero(jumps == 1)
    ev_t, ev_from, ev_to = t_ev[ks + 1], mode[ks], mode[ks + 1]
    # insert the event nodes (a node already there is flagged)
    tol = 1e-9 * (1.0 + np.abs(t).max())
    new = ev_t[[np.min(np.abs(t - x)) > tol for x in ev_t]] if ev_t.size else ev_t
    tt = np.concatenate([t, new])
    order = np.argsort(tt, kind="stable")
    tt = tt[order]
    is_new = np.concatenate([np.zeros(t.size, bool), np.ones(new.size, bool)])[order]
    nan44 = np.full((new.size, 4, 4), np.nan)
    zz = np.concatenate([z, np.full((new.size, 4), np.nan)])[order]
    AA = np.concatenate([A, nan44])[order]
    BB = np.concatenate([B, nan44])[order]
    idx = np.clip(np.searchsorted(t, tt, side="right"), 0, t.size - 1)
    mm = np.concatenate([mode, np.zeros(new.size, int)])[order]
    mm[is_new] = mode[idx[is_new]]  # mode after the event = mode at the next point
    tn = np.interp(tt, t, tau_n)
    tn[~is_new] = tau_n
    zz[is_new] = np.column_stack([np.interp(tt[is_new], t, z[:, c]) for c in range(4)])
    event_node = np.array([np.min(np.abs(ev_t - x)) <= tol if ev_t.size else False
                           for x in tt])
    return CoupledOrbit(params=d, t=tt, z=zz, A=AA, B=BB, tau_n=tn, mode=mm,
                        event_node=event_node, events_t=ev_t, events_from=ev_from,
                        events_to=ev_to, source="cosim",
                        meta={"step": res.step, "t_star": ts, "L_star": L})


def record_names(instance: str = "drillbit") -> list[str]:
    """The DrillBit outputs :func:`orbit_from_cosim` needs (a ``record`` list for Master)."""
    names = ["omega_bit", "rop", "depth", "phi_bit", "phi_top", "t_n", "mode", "t_event",
             "n_events"]
    names += [f"J_{b}_{i}_{j}" for b in "AB" for i in range(4) for j in range(4)]
    return [f"{instance}.{n}" for n in names]
