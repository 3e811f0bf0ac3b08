"""SSP 1.0 file of the drilling system: both FMUs, their parameters and connections.

``write_ssp(path, fmus_dir, ...)`` writes an .ssp archive (SystemStructure.ssd plus the FMUs in
resources/) that a second tool loads (tests: libcosim through libcosimpy). Every file written
validates against the SSP 1.0.1 schemas (:mod:`.ssp_schema`; checked before it is written).
"""

from __future__ import annotations

import math
import zipfile
from pathlib import Path
from xml.sax.saxutils import quoteattr

from .ssp_schema import check_ssd
from .system import CONNECTIONS

_NS = ('xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon" '
       'xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription" '
       'xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues"')


def _param(name: str, value) -> str:
    if isinstance(value, bool):
        v = f'<ssv:Boolean value="{str(value).lower()}"/>'
    elif isinstance(value, int):
        v = f'<ssv:Integer value="{value}"/>'
    else:
        x = float(value)
        # XML Schema's lexical forms of the non-finite doubles (repr gives nan, inf)
        text = repr(x) if math.isfinite(x) else ("NaN" if x != x else "INF" if x > 0 else "-INF")
        v = f'<ssv:Real value="{text}"/>'
    return f'<ssv:Parameter name={quoteattr(name)}>{v}</ssv:Parameter>'


def system_description(start: dict[str, dict], t_end: float,
                       components: dict[str, str] | None = None,
                       connections: list[tuple[str, str]] | None = None,
                       name: str = "DrillingSystem") -> str:
    """SystemStructure.ssd text; start = {instance: {parameter: value}}.

    components: {instance: FMU file name in resources/} (default: the two-FMU drilling
    system); connections: ("instance.output", "instance.input") pairs (default CONNECTIONS).
    The communication step is the importer's choice (libcosim: ``step_size`` in ns).
    """
    files = components or {"topdrive": "TopDrive.fmu", "drillbit": "DrillBit.fmu"}
    links_ = CONNECTIONS if connections is None else connections
    conn = {}
    for a, b in links_:
        (ea, ca), (eb, cb) = a.split(".", 1), b.split(".", 1)
        conn.setdefault(ea, []).append((ca, "output"))
        conn.setdefault(eb, []).append((cb, "input"))
    comps = []
    for inst, fname in files.items():
        connectors = "".join(f'<ssd:Connector name="{c}" kind="{k}"><ssc:Real/></ssd:Connector>'
                             for c, k in conn.get(inst, []))
        params = "".join(_param(k, v) for k, v in start.get(inst, {}).items())
        binding = ("<ssd:ParameterBindings><ssd:ParameterBinding><ssd:ParameterValues>"
                   f'<ssv:ParameterSet version="1.0" name="{inst}"><ssv:Parameters>{params}'
                   "</ssv:Parameters></ssv:ParameterSet></ssd:ParameterValues>"
                   "</ssd:ParameterBinding></ssd:ParameterBindings>") if params else ""
        if connectors:  # (an empty ssd:Connectors is not valid SSP: it is left out)
            connectors = f"<ssd:Connectors>{connectors}</ssd:Connectors>"
        comps.append(f'<ssd:Component name="{inst}" source="resources/{fname}" '
                     f'type="application/x-fmu-sharedlibrary">{connectors}'
                     f"{binding}</ssd:Component>")
    links = "".join(
        f'<ssd:Connection startElement="{a.split(".", 1)[0]}" '
        f'startConnector="{a.split(".", 1)[1]}" '
        f'endElement="{b.split(".", 1)[0]}" endConnector="{b.split(".", 1)[1]}"/>'
        for a, b in links_)
    return (f'<?xml version="1.0" encoding="UTF-8"?>\n<ssd:SystemStructureDescription {_NS} '
            f'version="1.0" name="{name}"><ssd:System name="{name}">'
            f"<ssd:Elements>{''.join(comps)}</ssd:Elements>"
            f"{f'<ssd:Connections>{links}</ssd:Connections>' if links else ''}"
            f'</ssd:System><ssd:DefaultExperiment startTime="0" '
            f'stopTime="{t_end!r}"/>'
            f"</ssd:SystemStructureDescription>\n")


def write_system(path: str | Path, fmus: dict[str, str | Path],
                 connections: list[tuple[str, str]], start: dict[str, dict] | None = None,
                 t_end: float = 10.0, name: str = "System", check: bool = True) -> Path:
    """Write an .ssp archive of any system: fmus = {instance: path of its .fmu}. check: the
    SystemStructure.ssd is validated against the SSP 1.0.1 schemas first (ValueError naming
    the element, no file written); False only for tests that need a file the schemas refuse."""
    path = Path(path)
    files = {inst: Path(f).name for inst, f in fmus.items()}
    ssd = system_description(start or {}, t_end, files, connections, name)
    if check:
        check_ssd(ssd)  # the file this package writes is valid SSP 1.0 (ssp_schema), or none
    tmp = path.with_name(path.name + ".part")
    with zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as z:
        z.writestr("SystemStructure.ssd", ssd)
        for inst, f in fmus.items():
            if f"resources/{files[inst]}" not in z.namelist():
                z.write(f, f"resources/{files[inst]}")
    tmp.replace(path)
    return path


def write_ssp(path: str | Path, fmus_dir: str | Path, start: dict[str, dict] | None = None,
              t_end: float = 10.0) -> Path:
    """Write the .ssp archive of the two-FMU drilling system (FMUs copied into it)."""
    fmus_dir = Path(fmus_dir)
    return write_system(path, {"topdrive": fmus_dir / "TopDrive.fmu",
                               "drillbit": fmus_dir / "DrillBit.fmu"}, CONNECTIONS, start,
                        t_end, "DrillingSystem")
