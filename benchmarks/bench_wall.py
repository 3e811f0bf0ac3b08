"""Benchmark of the wall friction along the string (issue 16 item 10; docs/string.md "Wall
friction along the string").

In one process, alternating, best of ``--rounds``:

* the stepper alone on well-3km's torsional line (934 cells, 1 ms): a step with and without
  the face pass (us per step, and per face);
* the J well (`well-j-2500`, 777 torsional and 478 axial cells at 1 ms) in process, SoftSpeed,
  on bottom at 60 rpm: with the wall friction of the preset (both families and their
  exchange) against the same system without it (real-time factors, the ratio);
* off bottom at 5 rpm from rest with the stiff PI (torsion only): real-time factor and the
  stick-slip figures docs/string.md quotes (time stuck, period, surface-torque swing against
  the lumped estimate 2 (1 - mu_d/mu_s) mu_s integral(N r_o)).

    python benchmarks/bench_wall.py [--t-end 20] [--rounds 3]
"""

from __future__ import annotations

import argparse
import dataclasses
import time

import numpy as np

from fmu_drill.jit import njit
from fmu_drill.numerics import string_friction as SF
from fmu_drill.numerics import string_stepper as W
from fmu_drill.numerics.drilling_system import DrillingSystem, drilling_metrics
from fmu_drill.numerics.string_kernel import StringModel
from fmu_drill.numerics.string_wall import face_loads, faces_stepped
from fmu_drill.physics.string import load_string_preset
from fmu_drill.physics.torque_drag import torque_drag
from fmu_drill.physics.well import Well


def stepper(rounds: int) -> None:
    p = load_string_preset("well-3km")
    s = p.string
    bare = StringModel(s, dt=1e-3)
    fr = StringModel(s, dt=1e-3, friction=True)
    _, PR = face_loads(fr, lambda md: np.full(np.shape(md), 500.0), p.lumped_length)
    fr.set_wall_friction(SF.face_parameters(fr.Z, 0.3 * PR, 0.2 * PR, 0.0635, 0.0, 0))
    for m in (bare, fr):
        m.set_steady(6.0, 0.0)
        m.advance(m.t + 1.0)
    best = {}
    for _ in range(rounds):
        for name, m in (("bare", bare), ("friction", fr)):
            t = time.process_time()
            m.advance(m.t + 20.0)
            best[name] = min(best.get(name, np.inf), (time.process_time() - t) / 20000)
    print(f"stepper, well-3km torsion ({bare.n} cells, 1 ms): bare {best['bare'] * 1e6:.2f} "
          f"us/step, with friction {best['friction'] * 1e6:.2f} us/step; the face pass "
          f"{(best['friction'] - best['bare']) * 1e9 / (fr.n - 1):.2f} ns per face")


def system(t_end: float, rounds: int) -> None:
    p = load_string_preset("well-j-2500")
    flat = dataclasses.replace(p, well=Well(p.well.trajectory, 0.0, 0.0))
    best = {}
    for _ in range(rounds):
        for name, preset in (("friction", p), ("none", flat)):
            s = DrillingSystem.from_preset(preset, controller="softspeed", rpm=60.0)
            s.run(1.0)  # compiled and settled
            t = time.process_time()
            s.run(1.0 + t_end, record_every=10)
            best[name] = min(best.get(name, np.inf), time.process_time() - t)
    strings = DrillingSystem.from_preset(p).strings
    cells = strings.cells
    contact = faces_stepped(strings)
    rf, rn = t_end / best["friction"], t_end / best["none"]
    cost = (best["friction"] - best["none"]) / (t_end / 1e-3)
    print(f"J well on bottom, SoftSpeed 60 rpm, cells {cells}: with wall friction {rf:.0f}x "
          f"real time (CPU), without {rn:.0f}x; ratio {rf / rn:.2f} (issue 16: >= 400x); "
          f"the friction {cost * 1e6:.2f} us a step, {cost * 1e9 / contact:.2f} ns per face "
          f"in contact ({contact} of {cells[0] + cells[1] - 2} faces stepped: the vertical "
          f"part has no normal force), the exchange included")


def off_bottom(rounds: int) -> None:
    p = load_string_preset("well-j-2500")
    best = np.inf
    r = None
    for _ in range(rounds):
        s = DrillingSystem.from_preset(p, controller="stiff", rpm=5.0, off_bottom=True,
                                       start="rest")
        t = time.process_time()
        r = s.run(90.0, record_every=10)
        best = min(best, time.process_time() - t)
    m = drilling_metrics(r, 0.108)
    k = r.t.size // 2
    swing = float(np.ptp(r["torque_top"][k:]))
    w = p.well
    ts = torque_drag(p, mu=w.friction_static).torque_rotating
    est = 2 * (1 - w.friction_dynamic / w.friction_static) * ts
    print(f"J well off bottom, stiff PI 5 rpm from rest, 90 s: {90.0 / best:.0f}x real time "
          f"(CPU); stuck {m['stick_fraction']:.3f}, period {m['stick_slip_period']:.2f} s, "
          f"surface-torque swing {swing:.0f} N m against the lumped estimate {est:.0f} N m "
          f"(break-off torque {ts:.0f} N m), ratio {swing / est:.2f}")


@njit(numpy_errors=True, nrt=False)
def _loop_alone(A, B, CAPS, CAPD, Wv, FF, VO, reps):
    """The face pass's Coulomb loop (string_friction._run) over one run and its work sum
    (string_friction._work), ``reps`` times."""
    work = 0.0
    for _ in range(reps):
        SF._run(A, B, CAPS, CAPD, Wv, FF, VO, A.size, 0.5, 0.5, 2.0, 0.5, 0.0635, 1.0, 0.0, 1.0)
        work += SF._work(FF, Wv, A.size)
    return work


@njit(numpy_errors=True, nrt=False)
def _loop_without_share(A, B, CAPS, CAPD, Wv, FF, VO, reps):
    """The same loop with the kinetic capacity taken as it is (no combined-slip share: no
    division, no square root): what they cost."""
    for _ in range(reps):
        for q in range(A.size):
            A[q], B[q], Wv[q], FF[q] = SF._face(A[q], B[q], CAPD[q], 0.5, 0.5, 2.0, 0.5)


@njit(nrt=False)
def _exchange_alone(Ft, It, Fa, Ia, reps):  # noqa: E741
    for _ in range(reps):
        W.exchange_lines(Ft, It, Fa, Ia)


def floor(rounds: int) -> None:
    rng = np.random.default_rng(1)
    m, reps = 304, 20000
    # sliding faces (speeds of either sign, the other family's speed nonzero), the capacity
    # above or below the free force: both branches of every select
    args = [rng.normal(size=m), rng.normal(size=m), np.full(m, 0.3), np.full(m, 0.2),
            rng.normal(size=m), np.zeros(m), 0.1 * rng.normal(size=m)]
    _loop_alone(*args, 10)
    _loop_without_share(*args, 10)
    s = DrillingSystem.from_preset("well-j-2500", controller="softspeed", rpm=60.0)
    s.run(1.0)
    st = s.strings
    lines = (st.torsion.F.copy(), st.torsion.I.copy(), st.axial.F.copy(), st.axial.I.copy())
    _exchange_alone(*lines, 10)
    best_loop = best_x = best_bare = np.inf
    for _ in range(rounds):
        t = time.process_time()
        _loop_alone(*args, reps)
        best_loop = min(best_loop, (time.process_time() - t) / reps / m)
        t = time.process_time()
        _loop_without_share(*args, reps)
        best_bare = min(best_bare, (time.process_time() - t) / reps / m)
        t = time.process_time()
        _exchange_alone(*lines, reps)
        best_x = min(best_x, (time.process_time() - t) / reps)
    contact = faces_stepped(st)
    print(f"floor: the Coulomb loop alone {best_loop * 1e9:.2f} ns per face (one run of {m}; "
          f"{best_bare * 1e9:.2f} ns without the combined-slip share's division and root); "
          f"the exchange alone {best_x * 1e6:.2f} us a step ({best_x * 1e9 / contact:.2f} ns "
          f"per face in contact); J well, {contact} faces: "
          f"{(best_loop * contact + best_x) * 1e6:.2f} us a step at the least (400x real "
          f"time at 1 ms leaves 2.5 us a step for everything)")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--t-end", type=float, default=20.0)
    ap.add_argument("--rounds", type=int, default=3)
    a = ap.parse_args()
    stepper(a.rounds)
    system(a.t_end, a.rounds)
    off_bottom(max(1, a.rounds - 2))
    floor(a.rounds)


if __name__ == "__main__":
    main()
