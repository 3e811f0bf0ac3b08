"""The trivial pythonfmu FMU (one input copied to one output): the floor of pythonfmu's own
cost, for the leak test (tests/test_fmu_leak.py) and the call profile
(benchmarks/profile_fmi_calls.py)."""

from pythonfmu import Fmi2Causality, Fmi2Slave, Real


class Trivial(Fmi2Slave):
    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.u = 0.0
        self.y = 0.0
        self.register_variable(Real("u", causality=Fmi2Causality.input, start=0.0))
        self.register_variable(Real("y", causality=Fmi2Causality.output))

    def do_step(self, current_time, step_size):
        self.y = self.u
        return True
