"""Regime maps of the coupled model, built on a sweep file (:mod:`.sweep`).

A coupled sweep over two parameters gives at every point the regime label of the metrics
(stick-slip, bit-bouncing, torsional-oscillation, anti-resonance, equilibrium) and the
stick-slip severity SSI; :func:`regime_map` reads the file and draws the map. Two standard
maps (:data:`STANDARD_MAPS`): omega0 against v0 (dimensionless, the anti-resonance preset's
n, psi, lambda, beta) and, for the SI ``field`` preset, surface speed [rev/min] against
weight on bit [kN] - the stability map drilling engineers read.

    fmu-drill sweep coupled --grid omega0=1:8:15 --grid v0=0.2:2:15 --map dim.png
    fmu-drill sweep coupled --preset field --grid rpm=30:180:16 --grid wob=32e3:80e3:16 \\
        --map field.png
    fmu-drill regime-map sweep-coupled.jsonl --out map.png
"""

from __future__ import annotations

import math
import re
from collections import Counter
from pathlib import Path

import numpy as np

from ..errors import ParameterError
from .sweep import RPM, SI_ALIASES, load_sweep

# name -> (axis label, scale applied to the values for display)
AXES = {
    "omega0": ("omega0 = Omega0 sqrt(I/C)   (dimensionless rotary speed)", 1.0),
    "v0": ("v0 = V0 t*/L*   (dimensionless rate of penetration)", 1.0),
    "psi": ("psi = a zeta eps I/(M C)   (axial/torsional stiffness)", 1.0),
    "lambda": ("lambda   (bluntness number)", 1.0),
    "beta": ("beta = mu gamma zeta", 1.0),
    "rpm": ("surface (top-drive) speed  [rev/min]", 1.0),
    "wob": ("weight on bit  [kN]", 1e-3),
    "W0": ("weight on bit W0  [kN]", 1e-3),
    "Omega0": ("surface speed Omega0  [rad/s]", 1.0),
}

STANDARD_MAPS = {
    "dimensionless": {"preset": "anti-resonance", "grid": ["omega0=1:8:15", "v0=0.2:2:15"]},
    "field": {"preset": "field", "grid": ["rpm=30:180:16", "wob=32e3:80e3:16"]},
}


def _spacing_log(v: np.ndarray) -> bool:
    if v.size < 3 or np.any(v <= 0):
        return False
    d, r = np.diff(v), v[1:] / v[:-1]
    return bool(np.ptp(r) < 1e-6 * r.mean() and np.ptp(d) > 1e-6 * abs(d.mean()))


def regime_grid(path: str | Path, x: str | None = None, y: str | None = None) -> dict:
    """The map's arrays from a sweep file: x and y values, regime labels and SSI on the grid
    (row j = y[j], column i = x[i]); failed points are None / nan."""
    head, recs = load_sweep(path)
    if head.get("model") != "coupled":
        raise ParameterError("sweep file", str(path), "a coupled-model sweep (it is "
                             f"{head.get('model')})")
    names = list(head.get("names", []))
    if x is None and y is None:
        if len(names) != 2:
            raise ParameterError("sweep file", str(path), "a sweep over two parameters (it "
                                 f"varies {', '.join(names) or 'none'}; give --x and --y)")
        y, x = names
    if x is None or y is None or x == y or x not in names or y not in names:
        raise ParameterError("--x/--y", f"{x}/{y}", "two different swept parameters of the "
                             f"file: {', '.join(names)}")
    xs = sorted({r["params"][x] for r in recs if x in r["params"]})
    ys = sorted({r["params"][y] for r in recs if y in r["params"]})
    if not xs or not ys:
        raise ParameterError("sweep file", str(path), "finished points to draw")
    xi = {v: i for i, v in enumerate(xs)}
    yi = {v: j for j, v in enumerate(ys)}
    regime = np.full((len(ys), len(xs)), None, dtype=object)
    ssi = np.full((len(ys), len(xs)), np.nan)
    stick = np.full((len(ys), len(xs)), np.nan)
    errors = []
    others = [n for n in names if n not in (x, y)]
    for r in recs:
        p = r["params"]
        if x not in p or y not in p:
            continue
        j, i = yi[p[y]], xi[p[x]]
        if regime[j, i] is not None and others:
            continue  # more than two swept names: keep the first point of each cell
        if r.get("error"):
            errors.append(r["error"])
            continue
        regime[j, i] = r.get("regime")
        ssi[j, i] = np.nan if r.get("ssi") is None else r["ssi"]
        stick[j, i] = np.nan if r.get("stick_fraction") is None else r["stick_fraction"]
    return {"header": head, "x": x, "y": y, "xs": np.array(xs, dtype=float),
            "ys": np.array(ys, dtype=float), "regime": regime, "ssi": ssi,
            "stick_fraction": stick, "errors": errors, "points": len(recs)}


def _markers(head: dict, x: str, y: str, xs, ys) -> list[tuple[float, float, str]]:
    """Presets lying on the map's plane (same other parameters), as (x, y, name)."""
    from ..physics.coupled import DimParams, SIParams, list_presets, load_preset

    spec = head.get("spec", {})
    try:
        base = load_preset(spec.get("preset"))
    except (ParameterError, TypeError):
        return []
    fixed = spec.get("fixed", {})

    def values(p):
        d = p.to_dict()
        if "lambda_" in d:
            d["lambda"] = d.pop("lambda_")
        if isinstance(p, SIParams):
            d["rpm"], d["wob"] = p.Omega0 / RPM, p.W0
        return d

    ref = values(base)
    ref.update({k: v for k, v in fixed.items() if k in ref})
    out = []
    for name, _ in list_presets():
        try:
            p = load_preset(name)
        except ParameterError:
            continue
        if type(p) is not type(base) or not isinstance(p, (DimParams, SIParams)):
            continue
        v = values(p)
        skip = {x, y} | ({SI_ALIASES.get(x), SI_ALIASES.get(y)} - {None})
        skip |= {k for k, t in SI_ALIASES.items() if t in (x, y)}
        same = all(math.isclose(v[k], ref[k], rel_tol=1e-9) for k in ref if k not in skip
                   and isinstance(v.get(k), (int, float)))
        if same and xs[0] <= v[x] <= xs[-1] and ys[0] <= v[y] <= ys[-1]:
            out.append((v[x], v[y], name))
    return out


def _failed_label(errors: list[str]) -> str | None:
    """'failed: <most common error kind>' for the legend (e.g. the integrator's Zeno stop)."""
    if not errors:
        return None
    kinds = Counter(re.split(r" \(| at t = | = ", e)[0][:48] for e in errors)
    kind, k = kinds.most_common(1)[0]
    more = f" and {len(kinds) - 1} other kinds" if len(kinds) > 1 else ""
    return f"failed: {kind}{more}" if k else None


def _base_text(head: dict, swept) -> str:
    """The parameters held fixed on the map, for its legend."""
    from ..physics.coupled import SIParams, load_preset

    spec = head.get("spec", {})
    try:
        base = load_preset(spec.get("preset"))
    except (ParameterError, TypeError):
        return ""
    fixed = spec.get("fixed", {})
    if isinstance(base, SIParams):
        d = base.to_dimensionless()
        return (f"\npreset {spec.get('preset')}: a = {base.a:g} m, n = {base.n},\n"
                f"I = {base.I:g} kg m2, C = {base.C:g} N m/rad,\nM = {base.M:g} kg, "
                f"l = {base.l:g} m, mu = {base.mu:g}\n(psi = {d.psi:.3g}, lambda = "
                f"{d.lambda_:.3g}, beta = {d.beta:.3g})" + (f"\nfixed {fixed}" if fixed else ""))
    vals = {k: v for k, v in base.to_dict().items()}
    vals["lambda"] = vals.pop("lambda_")
    vals.update(fixed)
    held = ", ".join(f"{k} = {v:g}" if isinstance(v, (int, float)) else f"{k} = {v}"
                     for k, v in vals.items() if k not in swept)
    return f"\nheld: {held}"


def regime_map(path: str | Path, out: str | Path, x: str | None = None, y: str | None = None,
               title: str | None = None) -> dict:
    """Draw the regime map of a coupled sweep file to ``out`` (PNG); return what it shows."""
    from ..plotting.regime_map import plot_regime_map

    g = regime_grid(path, x, y)
    x, y, head = g["x"], g["y"], g["header"]
    sx = AXES.get(x, (x, 1.0))
    sy = AXES.get(y, (y, 1.0))
    spec = head.get("spec", {})
    if title is None:
        title = (f"Regime map of the coupled model (base: preset {spec.get('preset')})"
                 + (f", t_end = {spec['t_end']:g}" if spec.get("t_end") else ""))
    marks = [(mx * sx[1], my * sy[1], f"{n} preset")
             for mx, my, n in _markers(head, x, y, g["xs"], g["ys"])]
    note = (f"{g['points']} points ({Path(path).name});\nregime and SSI of the settled "
            "second\nhalf of each run" + _base_text(head, (x, y)))
    counts = plot_regime_map(g["xs"] * sx[1], g["ys"] * sy[1], g["regime"], g["ssi"], str(out),
                             xlabel=sx[0], ylabel=sy[0], title=title,
                             xlog=_spacing_log(g["xs"]), ylog=_spacing_log(g["ys"]),
                             markers=marks, note=note, failed_label=_failed_label(g["errors"]))
    return {"x": x, "y": y, "points": g["points"], "counts": counts,
            "errors": sorted(set(g["errors"]))[:5], "markers": [m[2] for m in marks]}
