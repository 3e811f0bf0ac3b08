"""Test FMU: output y = 1 + t (a ramp) at the end of each step [-]."""

from pythonfmu import Fmi2Causality, Fmi2Slave, Real


class Source(Fmi2Slave):
    author = "fmu-drill tests"
    description = "ramp source"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.y = 1.0
        self.register_variable(Real("y", causality=Fmi2Causality.output))

    def do_step(self, current_time, step_size):
        self.y = 1.0 + current_time + step_size
        return True
