"""Behaviour of the DrillBit FMU: the coupled bit-rock model (issue 4) behind FMI 2.0, for any
bit-rock law (:func:`slave_class`; the default ``DrillBitSlave`` is the RGD law's).

Variables (SI; value references follow this order):

* parameters (defaults: the range table's, the field preset ``models/presets/field.toml``):
  the law's SI parameters (RGD: a, n, eps, zeta, sigma, l, mu, gamma) and the BHA's (I, M, C,
  W0, Omega0), ``friction`` (the law's treatments: 0 filippov, 1 switch, 2 smooth for RGD),
  ``h_internal`` [s] (internal step, smaller than the communication step), ``wob_from_input``
  (use the ``wob_in`` input instead of W0);
* inputs: ``omega_top`` [rad/s], ``wob_in`` [N]; probe inputs ``probe_dx_j``, ``probe_dxd_j``,
  ``probe_du`` (perturbations of x, x(t - t_n), omega_top at which ``xdot_i`` is evaluated);
* outputs: the contract's outputs, ``stuck``/``off_bottom`` as Booleans, the exported Jacobian
  ``J_A_i_j`` = d xdot_i/d x_j, ``J_B_i_j`` = d xdot_i/d x_j(t - t_n), ``J_Bu_i`` = d xdot_i/d
  omega_top (x = (phi_bit, omega_bit, depth, rop), i, j = 0..3) and the probe ``xdot_i``.

The Jacobian and the probe are computed when read (lazily); they have no direct dependency on
``omega_top`` except the probe outputs (declared in ModelStructure).
"""

from __future__ import annotations

import math
import struct
from dataclasses import fields, replace

import numpy as np

from ..physics.laws import BHA
from ..physics.laws import get as get_law
from ..ranges import DRILLBIT, FRICTIONS
from .slave import FmuSlave, Var, ranged

STATE = ("phi_bit", "omega_bit", "depth", "rop")
_WRITTEN = ("written",)  # _last_out: the compiled step wrote the outputs into the value array


def _parameters(law) -> list[Var]:
    """The parameters of the DrillBit FMU for ``law``: its SI parameters and the BHA's, the
    friction treatment among the law's, the numerical settings."""
    codes = [FRICTIONS.index(m) for m in law.methods]
    friction = replace(DRILLBIT["friction"], lo=min(codes), hi=max(codes), description=(
        "friction treatment: " + ", ".join(f"{FRICTIONS.index(m)} {m}" for m in law.methods)))
    return [
        *(ranged(r, "parameter") for r in {**law.parameters, **BHA}.values()),
        ranged(friction, "parameter"),
        *(ranged(DRILLBIT[name], "parameter") for name in ("h_internal", "perturbation")),
        Var("wob_from_input", "parameter", "", False, "take the weight on bit from input "
            "wob_in", type="Boolean"),
        Var("compiled_kernel", "parameter", "", True, "run the kernel compiled ahead of time "
            "(shipped for the build platform; false or missing: pure Python)", type="Boolean"),
    ]
_I = [ranged(DRILLBIT["omega_top"], "input"), ranged(DRILLBIT["wob_in"], "input")]
_PROBE_IN = ([Var(f"probe_dx_{j}", "input", "1", 0.0, f"probe: perturbation of {STATE[j]}")
              for j in range(4)]
             + [Var(f"probe_dxd_{j}", "input", "1", 0.0,
                    f"probe: perturbation of delayed {STATE[j]}") for j in range(4)]
             + [Var("probe_du", "input", "rad/s", 0.0, "probe: perturbation of omega_top")])
_O = [
    Var("omega_bit", "output", "rad/s", description="bit angular velocity"),
    Var("torque_string", "output", "N.m", description="string torque at the surface"),
    Var("torque_bit", "output", "N.m", description="torque on bit"),
    Var("wob", "output", "N", description="weight on bit (bit-rock force)"),
    Var("depth_of_cut", "output", "m", description="depth of cut per blade"),
    Var("rop", "output", "m/s", description="rate of penetration"),
    Var("depth", "output", "m", description="bit depth"),
    Var("t_n", "output", "s", description="delay t_n"),
    Var("stuck", "output", description="bit stuck (stick phase)", type="Boolean"),
    Var("off_bottom", "output", description="bit off bottom (bouncing)", type="Boolean"),
    Var("phi_bit", "output", "rad", description="bit angle"),
    Var("phi_top", "output", "rad", description="top angle"),
    Var("mode", "output", "1", description="mode index leaving now (fmu_drill.physics."
        "coupled.MODE_NAMES; Real so that masters record it)"),
    Var("t_event", "output", "s", description="time of the last event (mode change), -1 if "
        "none"),
    Var("n_events", "output", "1", description="number of events so far"),
]
_XU = ("rad", "rad/s", "m", "m/s")
_DU = ("rad/s", "rad/s2", "m/s", "m/s2")


_RATIO = {  # unit of d(num)/d(den) for the Jacobian entries
    ("rad/s", "rad"): "1/s", ("rad/s", "rad/s"): "1", ("rad/s", "m"): "rad/(m.s)",
    ("rad/s", "m/s"): "rad/m", ("rad/s2", "rad"): "1/s2", ("rad/s2", "rad/s"): "1/s",
    ("rad/s2", "m"): "rad/(m.s2)", ("rad/s2", "m/s"): "rad/(m.s)", ("m/s", "rad"): "m/(rad.s)",
    ("m/s", "rad/s"): "m/rad", ("m/s", "m"): "1/s", ("m/s", "m/s"): "1",
    ("m/s2", "rad"): "m/(rad.s2)", ("m/s2", "rad/s"): "m/(rad.s)", ("m/s2", "m"): "1/s2",
    ("m/s2", "m/s"): "1/s",
}
_J = ([Var(f"J_A_{i}_{j}", "output", _RATIO[_DU[i], _XU[j]],
           description=f"d der({STATE[i]})/d {STATE[j]}") for i in range(4) for j in range(4)]
      + [Var(f"J_B_{i}_{j}", "output", _RATIO[_DU[i], _XU[j]],
             description=f"d der({STATE[i]})/d {STATE[j]}(t - t_n)")
         for i in range(4) for j in range(4)]
      + [Var(f"J_Bu_{i}", "output", _RATIO[_DU[i], "rad/s"],
             description=f"d der({STATE[i]})/d omega_top") for i in range(4)])
_PROBE_OUT = [Var(f"xdot_{i}", "output", _DU[i], description=f"probe: der({STATE[i]}) at the "
                  "probe point", depends=tuple(v.name for v in _PROBE_IN) + ("omega_top",))
              for i in range(4)]

def variables(law) -> tuple[Var, ...]:
    """Every variable of the DrillBit FMU for ``law`` (value references in this order)."""
    return tuple(_parameters(law) + _I + _PROBE_IN + _O + _J + _PROBE_OUT)


class DrillBitSlave(FmuSlave):
    """pythonfmu slave of the DrillBit FMU with the RGD law (the class in models/ only names it;
    :func:`slave_class` gives the slave of another law)."""

    LAW = "rgd"
    VARIABLES = variables(get_law("rgd"))
    LAZY = tuple(v.name for v in _J + _PROBE_OUT)  # computed when read (_refresh)
    description = ("Bit-rock interaction with delayed depth of cut (Richard-Germay-Detournay), "
                   "fmu-drill; exports its Jacobian as outputs J_A_i_j, J_B_i_j, J_Bu_i")

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self._lazy_lo = self._vr["J_A_0_0"]
        self._jac_stale = True
        self._out_names = [v.name for v in _O]
        self._out_map: list | None = None  # (value reference, index in output_values, bool)
        self._last_out: tuple | None = None  # output_values() of the last _step

    # -- hooks ----------------------------------------------------------------------------
    def _create(self) -> None:
        from ..numerics.drillbit_model import DrillBitModel

        law = get_law(self.LAW)
        table = {**law.parameters, **BHA}
        params = law.si_class(**{f.name: (int(self[f.name]) if table[f.name].integer
                                          else float(self[f.name]))
                                 for f in fields(law.si_class)})
        h = float(self["h_internal"])
        if h > 0.0:  # refuse a delay history beyond the memory budget before allocating it
            from ..errors import ParameterError
            from ..numerics.coupled_integrator import min_step

            h_min = min_step(params.to_dimensionless()) * params.t_star
            if h < h_min:
                raise ParameterError("h_internal", h, f">= {h_min:.3g} s for these parameters "
                                     "(the delay history would exceed the memory budget)")
        extra = {"perturbation": float(self["perturbation"])} if self["perturbation"] else {}
        self.core = DrillBitModel(params, friction=FRICTIONS[int(self["friction"])],
                                  h=h if h > 0.0 else None, **extra)
        self._last_out = None
        vr = self._vr
        self._vr_in = (vr["omega_top"], vr["wob_in"], vr["wob_from_input"])
        self._t_star = params.t_star
        self._use_compiled_kernel()

    def _use_compiled_kernel(self) -> None:
        """The AOT-compiled coupled kernel if wanted and importable, else pure Python (logged)."""
        from ..numerics.coupled_aot import load, load_set_weight

        law = self.core.law.name
        adv, where = load(law) if self["compiled_kernel"] else (None, "compiled_kernel = false")
        # the weight input's set_weight from the same extension (None with no extension)
        self.core.integrator.use_kernel(adv, load_set_weight(law) if adv is not None else None)
        self.kernel = "compiled" if adv is not None else "python"
        self._fast = None  # the whole step in one compiled call (outputs declared in order)
        if adv is not None:
            from ..numerics.coupled_aot import load_step_row
            from ..numerics.coupled_model import S_NEV
            from ..numerics.drillbit_model import O_TEVENT

            fn = load_step_row(law)
            lo = self._vr[self._out_names[0]]
            order = [self._vr[k] for k in self._out_names] == list(
                range(lo, lo + len(self._out_names)))
            if fn is not None and order and self._out_names == list(self.core.OUTPUT_NAMES):
                # the integrator's arrays are taken at each call (its buffers): a history that
                # grows or a restored state replaces them
                self._fast = (fn, self.core.integrator, self.core.sc, self._vals, lo, S_NEV,
                              lo + O_TEVENT)
        self.log(f"coupled kernel: {'compiled ahead of time, ' if adv else 'pure Python ('}"
                 f"{where}{'' if adv else ')'}"
                 f"{'; each step (inputs, kernel, outputs) in one call' if self._fast else ''}")

    def _step(self, t_end: float) -> str | None:
        vals, (a, b, c) = self._mv, self._vr_in
        core = self.core
        fast = self._fast
        if fast is not None and fast[1].status == 0:  # not stopped (ST_UNBOUNDED)
            w, wob, use = vals[a], vals[b], bool(vals[c])
            if math.isfinite(w) and (not use or (math.isfinite(wob)
                                                 and (wob >= 0.0 or core.lifts_off))):
                # the step, the inputs (DrillBitModel.set_inputs' checks made here) and the
                # outputs into the value array in one compiled call (drillbit_model.step_row)
                fn, it, sc, v, lo, nev, tev = fast
                st = fn(t_end, w, wob, use, *it.buffers, sc, v, lo)
                core.set_held_inputs(w, wob if use else None)
                if st == 0:
                    if it.S[nev] == 0:  # no event in the kernel's buffer: the flushed ones
                        vals[tev] = core.last_event_time()
                    self._last_out = _WRITTEN
                    return None
                # a buffer to flush or an error: the Python driver goes on from here
                core.integrator.advance(t_end / self._t_star)
                return self._check_out(t_end, core.output_values())
        core.set_inputs(vals[a], vals[b] if vals[c] else None)
        # DrillBitModel.advance without its time check (do_step has made it)
        core.integrator.advance(t_end / self._t_star)
        return self._check_out(t_end, core.output_values())

    def _check_out(self, t_end: float, out: tuple) -> str | None:
        self._last_out = out
        if not math.isfinite(sum(out)):
            names = self.core.OUTPUT_NAMES
            bad = next(k for k, x in zip(names, out, strict=True) if not math.isfinite(x))
            return f"the model diverged at t = {t_end!r}: {bad} = {out[names.index(bad)]!r}"
        return None

    def _outputs(self) -> None:
        out, self._last_out = self._last_out or self.core.output_values(), None
        if out is _WRITTEN:  # the compiled step has written them
            self._jac_stale = True
            return
        vals = self._vals
        if self._out_map is None:
            names = self.core.OUTPUT_NAMES
            vrs = [self._vr[k] for k in self._out_names]
            idx = [names.index(k) for k in self._out_names]
            lo = vrs[0]
            # outputs declared in the order of output_values: one packed copy per step (the
            # Booleans stuck, off_bottom are 1.0/0.0 in output_values as in the value array)
            contiguous = vrs == list(range(lo, lo + len(vrs))) and idx == list(range(len(idx)))
            pack = struct.Struct(f"={len(vrs)}d").pack_into
            self._out_map = (contiguous, lo, len(vrs), pack, list(zip(vrs, idx, strict=True)))
        contiguous, lo, m, pack, pairs = self._out_map
        if contiguous:
            pack(vals, 8 * lo, *out[:m])
        else:
            for vr, i in pairs:
                vals[vr] = float(out[i])
        self._jac_stale = True

    def _refresh(self, vrs) -> None:
        if self.core is None or max(vrs, default=-1) < self._lazy_lo:
            return
        vals, vr = self._vals, self._vr
        if self._jac_stale:
            jac = self.core.jacobian()
            A, B, Bu = (np.asarray(jac[k], dtype=float) for k in ("A", "B", "Bu"))
            for i in range(4):
                vals[vr[f"J_Bu_{i}"]] = float(Bu.reshape(4)[i])
                for j in range(4):
                    vals[vr[f"J_A_{i}_{j}"]] = float(A[i, j])
                    vals[vr[f"J_B_{i}_{j}"]] = float(B[i, j])
            self._jac_stale = False
        if max(vrs) >= vr["xdot_0"]:
            xdot = self._probe()
            for i in range(4):
                vals[vr[f"xdot_{i}"]] = float(xdot[i])

    def _probe(self) -> np.ndarray:
        """Vector field at the probe point (needs the model's ``vector_field``)."""
        f = getattr(self.core, "vector_field", None) or getattr(self.core, "rhs", None)
        if f is None:
            if not getattr(self, "_warned", False):
                self.log("the DrillBit model has no vector_field(x, xd, omega_top): probe "
                         "outputs are NaN")
                self._warned = True
            return np.full(4, np.nan)
        out = self.core.outputs()
        x = np.array([out[k] for k in STATE])
        xd = np.asarray(self.core.delayed_state(), dtype=float)
        dx = np.array([self[f"probe_dx_{j}"] for j in range(4)], dtype=float)
        dxd = np.array([self[f"probe_dxd_{j}"] for j in range(4)], dtype=float)
        return np.asarray(f(x + dx, xd + dxd, float(self["omega_top"]) + self["probe_du"]))


_CLASSES: dict = {"rgd": DrillBitSlave}


def slave_class(law: str = "rgd") -> type:
    """The DrillBit slave class of the bit-rock law ``law`` (its variables from the law's
    parameter table); built once per law."""
    cls = _CLASSES.get(law)
    if cls is None:
        found = get_law(law)
        cls = type(f"DrillBitSlave_{law.replace('-', '_')}", (DrillBitSlave,), {
            "LAW": law, "VARIABLES": variables(found),
            "description": f"Drill bit with the {law} bit-rock law ({found.summary}), "
                           "fmu-drill; exports its Jacobian as outputs J_A_i_j, J_B_i_j, "
                           "J_Bu_i"})
        _CLASSES[law] = cls
    return cls
