"""Test FMU: x' = u (exact for piecewise-constant u); discards any step longer than ``h_max``
[s] that starts inside [t_a, t_b) s, as a model with an internal accuracy limit would."""

from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real


class Discarder(Fmi2Slave):
    author = "fmu-drill tests"
    description = "integrator that discards long steps in a time window"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.u = 0.0
        self.x = 0.0
        self.h_max = 6e-4
        self.t_a = 0.2005  # mid-step: round-off in communication times cannot matter
        self.t_b = 0.3005
        self.register_variable(Real("u", causality=Fmi2Causality.input))
        self.register_variable(Real("x", causality=Fmi2Causality.output))
        for name in ("h_max", "t_a", "t_b"):
            self.register_variable(Real(name, causality=Fmi2Causality.parameter,
                                        variability=Fmi2Variability.tunable))

    def do_step(self, current_time, step_size):
        if self.t_a <= current_time < self.t_b and step_size > self.h_max:
            return False
        self.x += self.u * step_size
        return True
