"""Finite-difference check of the Jacobian a DrillBit FMU exports (J_A_i_j, J_B_i_j, J_Bu_i)
through its probe inputs, around a saved FMU state, on a running :class:`~.master.Master`.

DrillBit-specific (the variable names of docs/fmi.md), hence kept out of the generic master.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .master import Master


@dataclass
class JacobianCheck:
    """Exported Jacobian blocks of a DrillBit FMU and their finite-difference estimates.

    exported, fd: {"A": (4, 4), "B": (4, 4), "Bu": (4,)}; error: {block: max over entries of
    |fd - exported| / max(|exported row|)} (row-relative; 0 where the row is zero and fd is);
    t [s] of the check; outputs_unchanged: a step after the probes and the rollback equals a
    step without them, bit for bit.
    """

    t: float
    exported: dict
    fd: dict
    error: dict
    outputs_unchanged: bool

    @property
    def max_error(self) -> float:
        return max(self.error.values())


def _row_error(fd: np.ndarray, ex: np.ndarray) -> float:
    fd2, ex2 = np.atleast_2d(fd), np.atleast_2d(ex)
    if fd.ndim == 1:
        fd2, ex2 = fd2.T, ex2.T
    err = 0.0
    for r_fd, r_ex in zip(fd2, ex2, strict=True):
        scale = float(np.max(np.abs(r_ex)))
        diff = float(np.max(np.abs(r_fd - r_ex)))
        err = max(err, diff / scale if scale > 0 else (0.0 if diff < 1e-12 else np.inf))
    return err


def check_jacobian(master: Master, instance: str = "drillbit",
                   delta=(1e-7, 1e-7, 1e-10, 1e-10), delta_u: float = 1e-7,
                   step: float = 1e-3) -> JacobianCheck:
    """Check the exported J_A, J_B, J_Bu of ``instance`` by central differences of its probe.

    With the FMU state saved (fmi2GetFMUstate), each probe input (perturbation of x_j, of the
    delayed x_j and of omega_top) is set to +-delta and ``xdot`` read back; the state is then
    restored and one step is compared, bit for bit, with the same step taken from a copy of the
    state that never saw a probe (deserialised bytes), which proves the probes leave no trace.
    ``delta`` [rad, rad/s, m, m/s] per state component: small against the smoothing widths.
    """
    f = master.fmus[instance]
    s = f.slave  # fmpy's calls raise FMICallException on fmi2Error / fmi2Fatal
    vr = f.vr
    out = [vr(f"xdot_{i}") for i in range(4)]
    ex = {"A": np.array(s.getReal([vr(f"J_A_{i}_{j}") for i in range(4) for j in range(4)]))
          .reshape(4, 4),
          "B": np.array(s.getReal([vr(f"J_B_{i}_{j}") for i in range(4) for j in range(4)]))
          .reshape(4, 4),
          "Bu": np.array(s.getReal([vr(f"J_Bu_{i}") for i in range(4)]))}
    state = s.getFMUstate()
    clean = s.serializeFMUstate(state)
    fd = {"A": np.zeros((4, 4)), "B": np.zeros((4, 4)), "Bu": np.zeros(4)}
    probes = ([("A", j, f"probe_dx_{j}", delta[j]) for j in range(4)]
              + [("B", j, f"probe_dxd_{j}", delta[j]) for j in range(4)]
              + [("Bu", 0, "probe_du", delta_u)])
    for block, j, name, d in probes:
        s.setReal([vr(name)], [d])
        plus = np.array(s.getReal(out))
        s.setReal([vr(name)], [-d])
        minus = np.array(s.getReal(out))
        s.setReal([vr(name)], [0.0])
        col = (plus - minus) / (2 * d)
        if block == "Bu":
            fd["Bu"] = col
        else:
            fd[block][:, j] = col
    # rollback, then the same step from the probed and from the clean state
    t = master.t
    s.setFMUstate(state)
    rec = [v.valueReference for v in f.md.modelVariables
           if v.causality == "output" and v.type == "Real" and not v.name.startswith("xdot")]
    s.doStep(t, step)
    after_probe = s.getReal(rec)
    clean_state = s.deSerializeFMUstate(clean)
    s.setFMUstate(clean_state)
    s.doStep(t, step)
    after_clean = s.getReal(rec)
    s.setFMUstate(state)
    s.freeFMUstate(state)
    s.freeFMUstate(clean_state)
    err = {k: _row_error(fd[k], ex[k]) for k in ex}
    return JacobianCheck(t=t, exported=ex, fd=fd, error=err,
                         outputs_unchanged=after_probe == after_clean)
