"""docs/figures/motor_isolation.png: well-3km-motor at 40 rpm, 60 kN, the stiff PI, a
perturbed bit, 40 s in process, without and with its mud motor (the case of
tests/test_mud_motor.py::test_the_motor_isolates_the_bit_from_the_strings_stick_slip); prints
the SSI at the bit and at the string's bottom, the stick fraction and the surface torque's
range over the second half.

Run: python benchmarks/figure_motor.py [--out docs/figures/motor_isolation.png]
"""

from __future__ import annotations

import argparse

import numpy as np

from fmu_drill.numerics.drilling_system import DrillingSystem
from fmu_drill.physics.coupled import STUCK_MODES
from fmu_drill.plotting.motor import plot_motor_isolation


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", default="docs/figures/motor_isolation.png")
    a = ap.parse_args()
    runs = {}
    for motor in (None, True):
        s = DrillingSystem.from_preset("well-3km-motor", "stiff", rpm=40.0, wob=60e3,
                                       perturbation=1.0, motor=motor)
        r = s.run(40.0, record_every=5)
        runs[motor] = r
        k = r.t.size // 2
        ssi = {c: np.ptp(r[c][k:]) / (2 * np.mean(r[c][k:]))
               for c in ("omega_top", "omega_string_bottom", "omega_bit")}
        print(f"{'with' if motor else 'without'} the motor: SSI top {ssi['omega_top']:.4f}, "
              f"string bottom {ssi['omega_string_bottom']:.3f}, bit {ssi['omega_bit']:.3f}; "
              f"stuck {np.mean(np.isin(r['mode'][k:], STUCK_MODES)):.3f}; surface torque range "
              f"{np.ptp(r['torque_top'][k:]):.0f} N m")
    plot_motor_isolation(runs[None], runs[True], a.out, window=(30.0, 40.0),
                         title="well-3km-motor, 40 rpm, 60 kN, stiff PI, perturbed bit")
    print(a.out)


if __name__ == "__main__":
    main()
