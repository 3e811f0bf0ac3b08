"""The main job's stage ``stability`` (issue 17 item 7): linear stability of steady drilling
on well-3km (docs/stability.md).

* the certified root set (coupled, SoftSpeed, 60 rpm, 45 kN, up to 20 Hz):
  ``stability_roots.png``;
* the Nyquist diagrams and margins of the axial and the torsional loop:
  ``stability_nyquist.png``;
* an 8 x 8 stability map over rpm x weight on bit beside the simulated regime of the same
  grid (20 s runs of the in-process system): ``stability_map.png``;
* the time-domain check (a perturbed steady drilling of the in-process system, 0.5 ms; the
  root of the string as discretised) and the lumped special case (the paper's characteristic
  roots of the field preset).
"""

from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np

PRESET = "well-3km"


def stability_study(out: Path, size: int = 8, simulate: float = 20.0) -> dict:
    """Every number of the stage (the fields of :class:`~.results.StabilityResult`)."""
    from ..numerics.stability import LinearDrilling, linear_from_preset
    from ..numerics.stability_check import time_domain_check
    from ..numerics.stability_loops import loop_gains
    from ..physics.coupled import characteristic_roots, load_preset
    from ..plotting.stability import plot_nyquist, plot_roots, plot_stability_map
    from .stability_map import MapSpec, map_summary, stability_map

    t0 = time.perf_counter()
    lin = linear_from_preset(PRESET, "softspeed")
    rs = lin.roots(20.0)
    d = rs.to_dict(rs.roots.size)
    title = f"{PRESET}, coupled, SoftSpeed, 60 rpm, 45 kN"
    plot_roots(d, out / "stability_roots.png", title=title)
    loops = loop_gains(lin, 20.0)
    plot_nyquist(loops, out / "stability_nyquist.png", title=title)
    spec = MapSpec(PRESET, "rpm", tuple(np.linspace(40.0, 160.0, size)), "wob",
                   tuple(np.linspace(35e3, 80e3, size)), fmax=10.0, simulate=simulate)
    m = stability_map(spec, workers=2)
    plot_stability_map(m["xs"], m["ys"] / 1e3, m["rmax"], m["count"],
                       out / "stability_map.png", "rpm", "weight on bit [kN]",
                       title=f"{PRESET}, SoftSpeed: linear stability (roots below 10 Hz) "
                       f"and the regime of {simulate:g} s simulations", regime=m["regime"])
    step = 5e-4
    s0 = linear_from_preset(PRESET, "softspeed", string_dt=step).roots(20.0).roots[0]
    chk = time_domain_check(PRESET, s0, (4.0, 6.5), "softspeed", step=step,
                            perturbation=1e-7)
    p = load_preset("field")
    dim = p.to_dimensionless()
    ts = p.t_star
    im_max = 3.0 * math.sqrt(dim.n * dim.psi) + 3.0
    lump = LinearDrilling(axial=(), torsion=(), M=p.M, I=p.I, C=p.C, end_inertia=0.0,
                          k_c=p.n * p.a * p.zeta * p.eps, k_t=p.n * p.a ** 2 * p.eps / 2,
                          rho=p.V0 / p.Omega0, t_n=p.t_n0, top="velocity", hook="load")
    lr = lump.roots(0.999 * im_max / ts / (2 * math.pi), re_min=-3.0 / ts)
    ref = characteristic_roots(dim)
    ref = ref[ref.imag < 0.999 * im_max]
    lumped = (float(np.max(np.abs(lr.roots * ts - ref))) if lr.roots.size == ref.size
              else math.inf)
    ms = map_summary(m)
    return {"preset": PRESET, "rightmost": d["rightmost"], "unstable_count": rs.unstable_count,
            "certified": rs.certified, "reason": rs.reason, "roots": d["roots"][:20],
            "margins": {k: v["margins"] for k, v in loops.items()},
            "time_check": chk, "lumped_max_difference": lumped,
            "lumped_certified": lr.certified,
            "map": {k: ms[k] for k in ("x", "y", "xs", "ys", "rmax", "count", "regime",
                                       "uncertified", "unstable_points", "wall_time")},
            "seconds": time.perf_counter() - t0}
