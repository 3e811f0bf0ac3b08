"""Read an SSP 1.0 system (``.ssp`` archive or a bare ``SystemStructure.ssd``) and run it.

Any system of FMI 2.0 co-simulation FMUs can be described this way, so a user can swap in an
own drill-string or controller FMU: ``read_ssp`` returns the components (instance name, FMU
path, parameter values), the connections and the default experiment; ``run_ssp`` runs them
with the fmpy :class:`~fmu_drill.cosim.master.Master` (Gauss-Seidel in the order of the file).

What is read: ``ssd:Component`` (``name``, ``source``), inline ``ssd:ParameterBinding`` values
and external ``.ssv`` parameter files (``source=``), ``ssd:Connection`` (Real connectors),
``ssd:DefaultExperiment`` (``startTime``, ``stopTime``). The .ssd and every .ssv are first
checked against the SSP schemas of their version (1.0: release 1.0.1; 2.0;
:mod:`.ssp_schema`): a violation is refused naming its line and element. Nested systems,
signal dictionaries and parameter mappings are refused with a message naming them.

Every defect of the file is a :class:`~fmu_drill.errors.ParameterError` naming the file, the
element and what is wrong (a missing FMU, an unknown variable, a connector that is not an
output/input of its FMU, a value of the wrong type or outside the FMU's min/max, an input
driven twice, a component feeding itself: :mod:`.ssp_checks`), raised before any FMU is
instantiated. An archive is unpacked once, member by member, within the sizes it declares
and :func:`~.ssp_checks.extract_limit` (a zip bomb is refused before anything is written);
``run_ssp`` takes the system ``read_ssp`` returned, so nothing is unpacked twice. An FMU that
refuses its parameters while it is set up is bad input too (ParameterError naming it).
"""

from __future__ import annotations

import math
import shutil
import tempfile
import xml.etree.ElementTree as ET
import zipfile
import zlib
from dataclasses import dataclass, field
from pathlib import Path

from ..errors import ParameterError
from .ssp_checks import (
    check_archive,
    check_connections,
    check_fmu_archive,
    check_parameters,
    extract_limit,
)
from .ssp_schema import first_violation

NS = {"ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
      "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
      "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon"}
_FMU_TYPES = ("application/x-fmu-sharedlibrary", None)


@dataclass
class SspComponent:
    """One FMU of the system: instance ``name``, ``path`` of the extracted .fmu, ``start``
    values, the SSV type of each (``kinds``: Real, Integer, Boolean, String, Enumeration) and
    the FMU's model description (``md``, read once)."""

    name: str
    path: Path
    start: dict = field(default_factory=dict)
    kinds: dict = field(default_factory=dict)
    md: object = None


@dataclass
class SspSystem:
    """A system read from an SSP file; ``workdir`` (extracted archive) is removed by close()."""

    name: str
    components: list[SspComponent]
    connections: list[tuple[str, str]]
    start_time: float = 0.0
    stop_time: float | None = None
    workdir: Path | None = None
    source: Path | None = None  # the file read
    fmi: str = "2.0"  # the FMI version of its FMUs (read_ssp with fmi="any": theirs)

    def close(self) -> None:
        if self.workdir is not None:
            shutil.rmtree(self.workdir, ignore_errors=True)
            self.workdir = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def _bad(path, what: str) -> ParameterError:
    return ParameterError("--ssp", str(path), f"a valid SSP 1.0 system file ({what})")


def _param_values(elem, path, kinds: dict) -> dict:
    """{name: value} of the ssv:Parameter elements; ``kinds`` gets each one's SSV type."""
    out = {}
    for p in elem.iterfind(".//ssv:Parameter", NS):
        name = p.get("name")
        if not name:
            raise _bad(path, "an ssv:Parameter without a name")
        v = next(iter(p), None)
        if v is None or v.get("value") is None:
            raise _bad(path, f"parameter {name!r} has no value")
        kind = v.tag.rsplit("}", 1)[-1]
        raw = v.get("value")
        try:
            if kind == "Real":
                out[name] = float(raw)
            elif kind in ("Integer", "Enumeration"):
                out[name] = int(raw)
            elif kind == "Boolean":
                if raw not in ("true", "false", "1", "0"):
                    raise ValueError(raw)
                out[name] = raw in ("true", "1")
            elif kind == "String":
                out[name] = raw
            else:
                raise _bad(path, f"parameter {name!r} has the unsupported type {kind}")
        except ValueError:
            raise _bad(path, f"parameter {name!r}: {raw!r} is not a {kind}") from None
        kinds[name] = kind
    return out


def _parse_xml(text: bytes, path, what: str):
    try:
        return ET.fromstring(text)
    except ET.ParseError as exc:
        raise _bad(path, f"{what} is not well-formed XML: {exc}") from None


def read_ssp(path: str | Path, fmi: str = "2.0") -> SspSystem:
    """Read (and for an archive, extract) an SSP system; check every FMU, parameter and
    connection (:mod:`.ssp_checks`). Extraction is capped by the sizes the archive declares
    (refused before anything is written) and by the bytes actually written. fmi: the FMI
    version every FMU must have ("2.0" for :func:`run_ssp`; "3.0" for
    :func:`fmu_drill.cosim.master3.run_ssp3`; "any": the first FMU's, 2.0 or 3.0, and every
    other the same, as ``cosim --ssp`` reads a file; ``SspSystem.fmi`` says which)."""
    if fmi not in ("2.0", "3.0", "any"):
        raise ParameterError("fmi", fmi, "'2.0', '3.0' or 'any'")
    path = Path(path)
    if not path.exists():
        raise ParameterError("--ssp", str(path), "an existing .ssp or .ssd file")
    if path.is_dir():
        raise ParameterError("--ssp", str(path), "a file (.ssp archive or .ssd), not a folder")
    workdir = None
    if zipfile.is_zipfile(path):
        workdir = Path(tempfile.mkdtemp(prefix="fmu-drill-ssp-"))
        try:
            _extract(path, workdir)
        except BaseException:
            shutil.rmtree(workdir, ignore_errors=True)
            raise
        ssd = workdir / "SystemStructure.ssd"
        if not ssd.exists():
            shutil.rmtree(workdir, ignore_errors=True)
            raise _bad(path, "no SystemStructure.ssd in the archive")
        base = workdir
    else:
        ssd, base = path, path.parent
    try:
        return _read_ssd(ssd, base, path, workdir, fmi)
    except BaseException:
        if workdir is not None:
            shutil.rmtree(workdir, ignore_errors=True)
        raise


def _extract(path: Path, workdir: Path) -> None:
    """Unpack the archive member by member, every CRC checked, no member outside
    ``workdir``, at most the declared sizes and :func:`.ssp_checks.extract_limit` bytes."""
    root = workdir.resolve()
    try:
        with zipfile.ZipFile(path) as z:
            check_archive(z, "the archive", path)
            for info in z.infolist():  # no member may leave the extraction folder
                target = (workdir / info.filename).resolve()
                if target != root and root not in target.parents:
                    raise _bad(path, f"archive member {info.filename} points outside the "
                               "archive")
            budget = extract_limit()
            for info in z.infolist():
                target = workdir / info.filename
                if info.is_dir():
                    target.mkdir(parents=True, exist_ok=True)
                    continue
                target.parent.mkdir(parents=True, exist_ok=True)
                budget -= _copy_member(z, info, target, budget, path)
    except (zipfile.BadZipFile, EOFError, zlib.error) as exc:
        raise _bad(path, f"unreadable archive: {' '.join(str(exc).split())}") from None
    except OSError as exc:
        raise _bad(path, f"cannot be unpacked: {exc.strerror or exc}") from None


def _copy_member(z, info, target: Path, budget: int, path) -> int:
    """Write one member; bytes beyond its declared size or the budget stop it (a header that
    lies). Returns the bytes written; a corrupted member fails its CRC check here."""
    n = 0
    with z.open(info) as src, open(target, "wb") as dst:
        while True:
            block = src.read(1 << 20)
            if not block:
                return n
            n += len(block)
            if n > info.file_size or n > budget:
                raise _bad(path, f"archive member {info.filename} unpacks to more than it "
                           "declares or than the limit (FMU_DRILL_SSP_LIMIT)")
            dst.write(block)


def _schema_valid(data: bytes, path, what: str) -> None:
    """The document against the SSP schemas of its version (:mod:`.ssp_schema`): the first
    violation, naming the element, is the file's defect."""
    why = first_violation(data, what)
    if why is not None:
        raise _bad(path, why)


def _read_ssd(ssd: Path, base: Path, path: Path, workdir, fmi: str = "2.0") -> SspSystem:
    data = ssd.read_bytes()
    root = _parse_xml(data, path, ssd.name)
    if root.tag != f"{{{NS['ssd']}}}SystemStructureDescription":
        raise _bad(path, "the root element is not ssd:SystemStructureDescription")
    _schema_valid(data, path, ssd.name)
    system = root.find("ssd:System", NS)
    if system is None:
        raise _bad(path, "no ssd:System")
    comps: list[SspComponent] = []
    for c in system.iterfind("ssd:Elements/*", NS):
        comp = _component(c, base, path)
        if any(x.name == comp.name for x in comps):
            raise _bad(path, f"two components named {comp.name!r}")
        comps.append(comp)
    if not comps:
        raise _bad(path, "no FMU components")
    conns = []
    for c in system.iterfind("ssd:Connections/ssd:Connection", NS):
        a = (c.get("startElement"), c.get("startConnector"))
        b = (c.get("endElement"), c.get("endConnector"))
        if not all(a) or not all(b):
            raise _bad(path, "a connection to or from the system boundary (startElement "
                       "and endElement must name components)")
        conns.append((f"{a[0]}.{a[1]}", f"{b[0]}.{b[1]}"))
    t0, t1 = _experiment(root.find("ssd:DefaultExperiment", NS), path)
    sys_ = SspSystem(system.get("name") or ssd.stem, comps, conns, t0, t1, workdir, path)
    _check_variables(sys_, path, fmi)
    return sys_


def _component(c, base: Path, path: Path) -> SspComponent:
    """One ssd:Component: its FMU and its parameter values (inline or in .ssv files)."""
    tag = c.tag.rsplit("}", 1)[-1]
    if tag != "Component":
        raise _bad(path, f"element {c.get('name')!r} is a {tag}; only FMU components "
                   "are supported")
    name, source = c.get("name"), c.get("source")
    if not name or not source:
        raise _bad(path, "a component without name or source")
    if c.get("type") not in _FMU_TYPES:
        raise _bad(path, f"component {name!r} has type {c.get('type')}; only FMUs")
    fmu = (base / source).resolve()
    if not fmu.is_file():
        raise ParameterError(f"component {name}", source,
                             f"an FMU present in the system ({fmu} is missing)")
    start: dict = {}
    kinds: dict = {}
    for b in c.iterfind("ssd:ParameterBindings/ssd:ParameterBinding", NS):
        if b.find("ssd:ParameterMapping", NS) is not None:
            raise _bad(path, f"component {name!r}: parameter mappings are not supported")
        src = b.get("source")
        if src:
            f = (base / src).resolve()
            if not f.is_file():
                raise ParameterError(f"component {name}", src,
                                     "an existing parameter file (.ssv)")
            data = f.read_bytes()
            root = _parse_xml(data, path, src)
            _schema_valid(data, path, src)
            start.update(_param_values(root, path, kinds))
        else:
            pv = b.find("ssd:ParameterValues", NS)
            if pv is not None:
                start.update(_param_values(pv, path, kinds))
    return SspComponent(name, fmu, start, kinds)


def _experiment(exp, path) -> tuple[float, float | None]:
    """(startTime, stopTime or None) of ssd:DefaultExperiment: finite, stop after start."""
    if exp is None:
        return 0.0, None
    try:
        t0 = float(exp.get("startTime", 0.0))
        t1 = float(exp.get("stopTime")) if exp.get("stopTime") else None
    except ValueError:
        raise _bad(path, "DefaultExperiment times are not numbers") from None
    if not math.isfinite(t0) or (t1 is not None and not (math.isfinite(t1) and t1 > t0)):
        raise _bad(path, "DefaultExperiment times finite, stopTime after startTime")
    return t0, t1


def _check_variables(system: SspSystem, path, fmi: str = "2.0") -> None:
    """Every FMU readable (and not a zip bomb), every parameter and connection meaningful
    (:mod:`.ssp_checks`)."""
    from fmpy import read_model_description

    mds = {}
    first = None  # (fmi "any": the component whose version the others must have)
    for c in system.components:
        check_fmu_archive(c, path)
        try:
            md = read_model_description(str(c.path))
        except Exception as exc:  # noqa: BLE001 - any unreadable FMU is the file's defect
            why = f"{type(exc).__name__}: {exc}"
            raise ParameterError(f"component {c.name}", c.path.name,
                                 f"a readable FMI {fmi} FMU ({why})") from None
        if fmi == "any":  # the first FMU's version, and then every FMU the same
            fmi = md.fmiVersion if md.fmiVersion in ("2.0", "3.0") else "2.0 or 3.0"
            first = c.name
        if md.fmiVersion != fmi or md.coSimulation is None:
            hint = (" (an FMI 3.0 system runs through fmu_drill.cosim.master3.run_ssp3 or "
                    "cosim --ssp)") if md.fmiVersion == "3.0" and fmi == "2.0" else ""
            if first is not None and c.name != first:
                hint = f" as {first} is (every FMU of a system one FMI version)"
            raise ParameterError(f"component {c.name}", c.path.name,
                                 f"an FMI {fmi} co-simulation FMU{hint}")
        c.md = md
        mds[c.name] = {v.name: v for v in md.modelVariables}
        check_parameters(c, mds[c.name], md.modelName)
    check_connections(system.connections, mds)
    system.fmi = fmi


def _md(c: SspComponent):
    if c.md is None:
        from fmpy import read_model_description

        c.md = read_model_description(str(c.path))
    return c.md


def can_roll_back(system: SspSystem) -> list[str]:
    """Names of the components that cannot save and restore their state."""

    out = []
    for c in system.components:
        cs = _md(c).coSimulation
        if not cs.canGetAndSetFMUstate:
            out.append(c.name)
    return out


# outputs left out of the default record: the exported Jacobian blocks and their probe of
# the DrillBit FMU (each read evaluates the model's Jacobians: 10x the cost of a step)
DEFAULT_SKIP = ("*.J_*", "*.xdot_*")


def record_list(system: SspSystem, patterns: list[str] | None = None) -> list[str]:
    """Outputs to record: those matching any of ``patterns`` ("instance.name" globs; default
    every Real (FMI 3.0: Float64) or Boolean output except DEFAULT_SKIP). Connected outputs
    are recorded in any case: the master reads them to feed the inputs."""
    from fnmatch import fnmatchcase


    names = []
    for c in system.components:
        for v in _md(c).modelVariables:
            if v.causality == "output" and v.type in ("Real", "Float64", "Boolean"):
                names.append(f"{c.name}.{v.name}")
    if patterns is None:
        return [n for n in names if not any(fnmatchcase(n, p) for p in DEFAULT_SKIP)]
    out = [n for n in names if any(fnmatchcase(n, p) for p in patterns)]
    for p in patterns:
        if not any(fnmatchcase(n, p) for n in names):
            raise ParameterError("--record", p, "a pattern matching an output of the system ("
                                 + ", ".join(names[:8]) + (", ..." if len(names) > 8 else "")
                                 + ")")
    return out


def run_ssp(path: str | Path | SspSystem, t_end: float | None = None, step: float = 1e-3,
            record: list[str] | None = None, progress=None, max_halvings: int = 4,
            chunk: int = 1000, record_every: int = 1, keep: float | None = 100.0):
    """Run an SSP system (a file, or the :class:`SspSystem` of ``read_ssp``, which the caller
    then closes); return (CosimResult, summary).

    record: output name patterns to record ("instance.variable" globs, see ``record_list``).
    record_every, keep: the result holds every ``record_every``-th communication point of the
    trailing ``keep`` seconds (None: the whole run), so memory is bounded for any ``t_end``;
    ``summary["kept"]`` says what was kept.

    t_end [s]: default the file's stopTime. The run goes in chunks of ``chunk`` steps with the
    FMU states saved before each (where every FMU can save its state): a step that an FMU
    discards (fmi2Discard) sends the run back to the chunk's start, which is redone with a
    state saved before every step, so the discarded step is rolled back and redone as halves
    (the fast loop costs nothing extra until a discard). Without state saving a discard is an
    error naming the FMU, the call and the time.
    """
    step = float(step)
    if isinstance(path, SspSystem):
        return _run(path, path.source, t_end, step, record, progress, max_halvings, chunk,
                    record_every, keep)
    with read_ssp(path) as system:
        return _run(system, path, t_end, step, record, progress, max_halvings, chunk,
                    record_every, keep)


def run_length(system: SspSystem, t_end: float | None, step: float) -> tuple[float, int]:
    """(t_end [s], steps) of a run of ``system``: t_end default the file's stopTime, a
    positive multiple of ``step``."""
    if t_end is None:
        if system.stop_time is None:
            raise ParameterError("--t-end", None, "given (the SSP file has no stopTime)")
        t_end = system.stop_time - system.start_time
    n = int(round(t_end / step))
    if n < 1 or abs(n * step - t_end) > 1e-9 * max(1.0, t_end):
        raise ParameterError("--t-end", t_end, f"a positive multiple of the step {step:g} s")
    return t_end, n


def _run(system, path, t_end, step, record, progress, max_halvings, chunk, record_every, keep):
    from .master import FmuSpec

    t_end, n = run_length(system, t_end, step)
    specs = [FmuSpec(c.name, c.path, c.start) for c in system.components]
    roll = not can_roll_back(system)
    record = record_list(system, record)
    every = max(1, int(record_every))
    chunk = max(every, chunk - chunk % every)  # decimation aligned across chunks
    t_first = (system.start_time if keep is None
               else system.start_time + max(0.0, t_end - keep))
    with _master(specs, system, record, path) as m:
        parts, rejected, wall = _chunks(m, system.start_time, n, step, chunk, every, roll,
                                        max_halvings, t_first, progress)
    return _result(system, path, parts, t_end, n, step, every, keep, t_first, rejected, wall,
                   roll)


def _master(specs, system, record, path):
    """The Master of the system; an FMU that refuses its start values while it is set up
    (out of its range, say) is bad input: ParameterError naming the file and the FMU."""
    from .master import CosimError, Master

    try:
        return Master(specs, system.connections, record=record, t0=system.start_time)
    except CosimError as exc:
        raise ParameterError("--ssp", str(path), f"a system whose FMUs accept its values "
                             f"({' '.join(str(exc).split())})") from None


def _chunks(m, t0, n, step, chunk, every, roll, max_halvings, t_first, progress):
    """Run ``n`` steps in chunks (rolled back and halved where an FMU discards a step);
    (the kept parts, rejected steps, wall time)."""
    from .master import CosimError

    parts, rejected, wall, k = [], 0, 0.0, 0
    while k < n:
        kk = min(n, k + chunk)
        t_to = t0 + kk * step
        states = m.get_states() if roll else None
        try:
            r = m.run(t_to, step, record_every=every)
        except CosimError as exc:
            if not (roll and "returned discard" in str(exc)):
                raise
            m.set_states(states)
            r = m.run(t_to, step, reject=lambda prev, new, cols: False,
                      max_halvings=max_halvings, record_every=every)
        finally:
            if states is not None:
                m.free_states(states)
        parts.append(r)
        while len(parts) > 1 and parts[1].t[0] <= t_first:  # older than the window
            parts.pop(0)
        rejected += r.rejected
        wall += r.wall_time
        k = kk
        if progress is not None:
            progress(k, n)
    return parts, rejected, wall


def _result(system, path, parts, t_end, n, step, every, keep, t_first, rejected, wall, roll):
    import numpy as np

    from .master import CosimResult

    t = np.concatenate([parts[0].t] + [p.t[1:] for p in parts[1:]])
    data = {c: np.concatenate([parts[0].data[c]] + [p.data[c][1:] for p in parts[1:]])
            for c in parts[0].data}
    first = int(np.searchsorted(t, t_first - 1e-9 * step))
    t = t[first:]
    data = {c: v[first:] for c, v in data.items()}
    res = CosimResult(t=t, data=data, units=parts[0].units, steps=n, rejected=rejected,
                      wall_time=wall, algorithm=parts[0].algorithm, step=step,
                      meta={"ssp": str(path)})
    summary = {"system": system.name, "components": [c.name for c in system.components],
               "connections": len(system.connections), "t_end": t_end, "step": step,
               "steps": n, "rejected": rejected, "rollback": roll, "wall_time": wall,
               "real_time_factor": t_end / wall if wall > 0 else None,
               "kept": {"t_start": float(t[0]), "t_end": float(t[-1]),
                        "record_every": every, "keep": keep, "rows": int(t.size),
                        "complete": bool(t[0] <= system.start_time)},
               "final": {k: float(v[-1]) for k, v in res.data.items()}}
    return res, summary
