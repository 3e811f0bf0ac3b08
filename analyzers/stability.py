"""The ``stability`` analyzer: linear stability of steady drilling of a string preset
(issue 17 item 5; docs/stability.md).

It runs :mod:`fmu_drill.numerics.stability` (the certified rightmost roots of the
linearized in-process system) and, with ``bit_jacobians``, rebuilds the bit's part of the
linearization from the Jacobians the DrillBit model exports (``DrillBitModel.jacobian``; with
``bit_fmu``, read from a built DrillBit FMU's J_A_i_j / J_B_i_j outputs through fmpy) at
steady drilling instead of from the RGD
law's parameters: k_c = -M A[3,2] (= M B[3,2]), k_c rho = M A[3,0], k_t = -I A[1,2] and
k_t rho - C = I A[1,0], C = I B_phi_top[1] (x = (Phi, Phi', U, U')), and reports how far its
roots are from the in-process ones. The result is an AnalysisResult whose ``period`` is 2 pi
over the rightmost root's frequency [s] and whose ``diagnostics`` hold the whole root set
(SI units: 1/s, Hz); ``converged`` is the certificate of the count.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from .hookspec import AnalyzerInfo, hookimpl
from .result import AnalysisResult

NAME = "stability"


class StabilityResult(AnalysisResult):
    """An AnalysisResult whose figure is the roots in the complex plane."""

    def plot(self, path) -> None:
        from fmu_drill.plotting.stability import plot_roots

        plot_roots(self.diagnostics["all_roots"], path, title=self.diagnostics["title"])

    def to_dict(self, orbit: bool = False) -> dict:
        d = super().to_dict(orbit)
        d["units"] = "SI (period [s]; roots: re [1/s], freq_hz [Hz])"
        d["diagnostics"] = {k: v for k, v in d["diagnostics"].items() if k != "all_roots"}
        return d


def bit_from_jacobians(lin, jac: dict):
    """``lin`` with its bit coefficients (k_c, k_t, rho, C) taken from the DrillBit model's
    Jacobians ``jac`` (SI, :meth:`fmu_drill.numerics.drillbit_model.DrillBitModel.jacobian`,
    or :func:`fmu_jacobians` from a built DrillBit FMU) at steady drilling; C from the
    top angle's column, or the FMU's spring ``jac["C"]``."""
    A, B = jac["A"], jac["B"]
    kc = -lin.M * A[3, 2]
    rho = lin.M * A[3, 0] / kc
    kt = -lin.I * A[1, 2]
    C = lin.I * jac["B_phi_top"][1, 0] if "B_phi_top" in jac else float(jac["C"])
    return replace(lin, k_c=kc, k_t=kt, rho=rho, C=C), {
        "k_c": kc, "k_t": kt, "rho": rho, "C": C,
        "delayed_k_c": lin.M * B[3, 2], "k_t_rho_minus_C": lin.I * A[1, 0]}


def fmu_jacobians(path, bit) -> dict:
    """The Jacobians a built DrillBit FMU (``path``, FMI 2.0) exports at steady drilling with
    the SI parameters ``bit`` (an SIParams): its outputs J_A_i_j and J_B_i_j (x = (Phi, Phi',
    U, U')) read at the first communication point through fmpy, and its spring C."""
    from dataclasses import fields

    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    from fmu_drill.errors import ParameterError

    md = read_model_description(str(path))
    if md.coSimulation is None or not md.modelName.startswith("DrillBit"):
        raise ParameterError("bit_fmu", str(path), "a DrillBit FMU (FMI 2.0 co-simulation; "
                             "`fmu-drill build --out DIR` writes DIR/DrillBit.fmu)")
    vr = {v.name: v.valueReference for v in md.modelVariables}
    f = FMU2Slave(guid=md.guid, unzipDirectory=extract(str(path)), instanceName="stability",
                  modelIdentifier=md.coSimulation.modelIdentifier)
    try:
        f.instantiate()
        f.setupExperiment(startTime=0.0)
        f.enterInitializationMode()
        names = [x.name for x in fields(bit) if x.name != "n"]
        f.setReal([vr[k] for k in names], [float(getattr(bit, k)) for k in names])
        f.setInteger([vr["n"]], [int(bit.n)])
        f.exitInitializationMode()
        get = lambda k: np.array(f.getReal([vr[f"{k}_{i}_{j}"] for i in range(4)  # noqa: E731
                                            for j in range(4)])).reshape(4, 4)
        out = {"A": get("J_A"), "B": get("J_B"), "C": f.getReal([vr["C"]])[0]}
        f.terminate()
    finally:
        f.freeInstance()
    return out


def run(settings: dict) -> StabilityResult:
    from fmu_drill.numerics.drillbit_model import DrillBitModel
    from fmu_drill.numerics.drilling_system import preset_system
    from fmu_drill.numerics.stability import linear_from_preset

    preset = settings.get("string_preset") or "well-3km"
    ctrl = settings.get("controller") or "softspeed"
    fam = settings.get("family") or "coupled"
    hook = settings.get("hook") or "load"
    fmax = float(settings.get("fmax") or 20.0)
    lin = linear_from_preset(preset, ctrl, settings.get("rpm"), settings.get("wob"), fam,
                             None, hook)
    rs = lin.roots(fmax)
    diag = {"result": rs.to_dict(), "steady": lin.steady,
            "all_roots": rs.to_dict(rs.roots.size),
            "title": f"{preset}, {fam}, {ctrl}, {lin.steady['rpm']:.0f} rpm"}
    if settings.get("bit_jacobians") or settings.get("bit_fmu"):
        _, _, bit, _ = preset_system(preset, ctrl, settings.get("rpm"), settings.get("wob"))
        jac = (fmu_jacobians(settings["bit_fmu"], bit) if settings.get("bit_fmu")
               else DrillBitModel(bit).jacobian())
        lin_j, coef = bit_from_jacobians(lin, jac)
        rj = lin_j.roots(fmax)
        n = min(rj.roots.size, rs.roots.size)
        diag["bit_jacobians"] = {
            "from": str(settings["bit_fmu"]) if settings.get("bit_fmu") else "DrillBitModel",
            "coefficients": coef,
            "law": {"k_c": lin.k_c, "k_t": lin.k_t, "rho": lin.rho, "C": lin.C},
            "unstable_count": rj.unstable_count, "certified": rj.certified,
            "max_root_difference": float(np.max(np.abs(rj.roots[:n] - rs.roots[:n])))
            if n else math.nan}
    r = rs.rightmost
    return StabilityResult(
        analyzer=NAME, converged=rs.certified, reason=rs.reason or "",
        period=2 * math.pi / r.imag if r is not None and r.imag > 0 else math.nan,
        diagnostics=diag, params={"preset": str(preset), "controller": ctrl, "family": fam,
                                  "hook": hook, "fmax_hz": fmax})


@hookimpl
def fmu_drill_analyzers():
    return [AnalyzerInfo(NAME, "linear stability of steady drilling of a string preset: "
                         "certified rightmost characteristic roots (docs/stability.md)",
                         False, ("filippov",))]


@hookimpl
def fmu_drill_analyzer_options(name, parser):
    if name != NAME:
        return
    parser.add_argument("--string-preset", dest="string_preset", default="well-3km",
                        help="string preset (default well-3km)")
    parser.add_argument("--controller", choices=("stiff", "softspeed", "ztorque"),
                        default="softspeed", help="top-drive controller (default softspeed)")
    parser.add_argument("--family", choices=("axial", "torsional", "coupled"),
                        default="coupled", help="the loop (default coupled)")
    parser.add_argument("--hook", choices=("load", "velocity"), default="load",
                        help="axial top (default: the hook load held)")
    parser.add_argument("--rpm", type=float, default=None,
                        help="surface speed in [1, 400] rpm (default: the preset's)")
    parser.add_argument("--wob", type=float, default=None,
                        help="weight on bit in (0, 1e7] N (default: the preset's)")
    parser.add_argument("--fmax", type=float, default=20.0,
                        help="frequency limit in (0, 1000] Hz (default 20)")
    parser.add_argument("--bit-jacobians", dest="bit_jacobians", action="store_true",
                        help="also linearize the bit from the DrillBit model's exported "
                        "Jacobians and compare the roots")
    parser.add_argument("--bit-fmu", dest="bit_fmu", default=None,
                        metavar="FMU", help="as --bit-jacobians, the Jacobians read from "
                        "this built DrillBit FMU's outputs J_A_i_j, J_B_i_j (`fmu-drill build "
                        "--out DIR` writes DIR/DrillBit.fmu)")


@hookimpl
def fmu_drill_analyze(name, problem, guess, settings):
    if name != NAME:
        return None
    del problem, guess  # the axial problem of the CLI does not apply
    return run(settings)
