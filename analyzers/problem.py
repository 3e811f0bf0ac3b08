"""The problem an analyzer solves: the axial equation (27)-(28), its friction treatment and
whether the constraint (34) w1(0) = -int_{-tau}^{0} w2 (I = 0) removes the continuum."""

from __future__ import annotations

from dataclasses import asdict, dataclass

from fmu_drill.physics.axial import AxialParams, MethodOptions


@dataclass(frozen=True)
class AxialProblem:
    """params: (taubar, lambda, vbar0); options: method and its settings; constraint: impose
    (34) (the original equation (8) with frozen delay) - off, cycles form a continuum in I."""

    params: AxialParams
    options: MethodOptions = MethodOptions()
    constraint: bool = True

    def describe(self) -> tuple[dict, dict]:
        o = asdict(self.options)
        o["constraint"] = self.constraint
        return self.params.to_dict(), o

    def with_tau(self, tau: float) -> AxialProblem:
        p = self.params
        return AxialProblem(AxialParams(tau, p.lambda_, p.v0), self.options, self.constraint)
