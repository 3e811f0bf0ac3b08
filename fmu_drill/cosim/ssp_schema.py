"""SSP files checked against the standard's XML schemas (SSP 1.0.1 and 2.0).

The schemas are package data (``ssp_xsd/``, with their 2-Clause BSD license), so the check
works from a wheel. A ``SystemStructure.ssd`` that declares ``version="1.0"`` is checked
against release 1.0.1, ``version="2.0"`` against 2.0 (both releases share the namespace
``http://ssp-standard.org/SSP1/...``); a parameter file (``.ssv``) by its ``version`` the
same way. Each check uses ``SystemStructureDescription.xsd`` with the ParameterValues,
ParameterMapping and SignalDictionary schemas of the same release imported beside it, so the
inline ``ssv:ParameterSet`` of a parameter binding (``xs:any processContents="lax"`` in the
SSD schema) is checked too.

lxml (libxml2) validates: it is already installed with fmpy (which parses model descriptions
with it), implements XML Schema 1.0 in C and reports the line and the element of each
violation. (xmlschema, the pure-Python alternative, would be a new dependency and slower;
neither implements XSD 1.1, which the ``*11.xsd`` variants need: they are shipped unchanged
and not used.)

:func:`first_violation` returns the first violation as one line naming the element, or None;
:func:`check_ssd` raises ``ValueError`` with it (the writer's own guard: a file the project
writes that fails its schema is a bug, never written).
"""

from __future__ import annotations

import re
from functools import lru_cache
from importlib.resources import files
from pathlib import Path

RELEASES = {"1.0": "1.0.1", "2.0": "2.0"}  # the version attribute -> the schema release
_NS = "http://ssp-standard.org/SSP1/"
PREFIXES = {f"{_NS}SystemStructureDescription": "ssd",
            f"{_NS}SystemStructureCommon": "ssc",
            f"{_NS}SystemStructureParameterValues": "ssv",
            f"{_NS}SystemStructureParameterMapping": "ssm",
            f"{_NS}SystemStructureSignalDictionary": "ssb"}
# what an XML Schema type violated means, added to its message
HINTS = {"xs:int": "a 32-bit integer, in [-2147483648, 2147483647]",
         "xs:double": "a number (NaN, INF and -INF for the non-finite ones)",
         "xs:boolean": "true, false, 1 or 0"}
_IMPORTED = ("SystemStructureDescription", "SystemStructureParameterValues",
             "SystemStructureParameterMapping", "SystemStructureSignalDictionary")


def schema_dir() -> Path:
    """The folder of the shipped XSDs (package data of ``fmu_drill.cosim``)."""
    return Path(str(files(__package__))) / "ssp_xsd"


@lru_cache(maxsize=4)
def schema(release: str):
    """The lxml schema of an SSP release ("1.0.1" or "2.0"), built once per process."""
    from lxml import etree

    d = schema_dir() / release
    imports = "".join(f'<xs:import namespace="{_NS}{n}" schemaLocation="{(d / n).as_uri()}.xsd"/>'
                      for n in _IMPORTED)
    text = f'<xs:schema xmlns:xs="http://www.w3.org/2001/XMLSchema">{imports}</xs:schema>'
    return etree.XMLSchema(etree.XML(text.encode()))


def _short(text: str) -> str:
    """A message with the namespaces written as their usual prefixes (ssd:, ssv:, ...)."""
    for uri, prefix in PREFIXES.items():
        text = text.replace("{" + uri + "}", prefix + ":")
    return " ".join(text.split())


def first_violation(data: bytes, what: str = "SystemStructure.ssd") -> str | None:
    """The first schema violation of the SSP document ``data`` (an .ssd, or an .ssv parameter
    file) as one line naming the element, e.g. ``SystemStructure.ssd line 3: element
    ssd:Connector, attribute 'kind': [facet 'enumeration'] The value 'outpt' is not an element
    of the set {...}``; None if it is valid. A version other than 1.0 or 2.0 (the schemas of
    this package) is a violation too; so is XML that is not well-formed."""
    from lxml import etree

    try:
        doc = etree.fromstring(data, parser=etree.XMLParser(resolve_entities=False,
                                                            no_network=True))
    except etree.XMLSyntaxError as exc:
        return f"{what} is not well-formed XML: {_short(str(exc))}"
    version = doc.get("version")
    if version not in RELEASES:
        tag = _short(f"{doc.tag}")
        return (f"{what} line {doc.sourceline}: element {tag}, attribute 'version' = "
                f"{version!r}: this package checks SSP versions {', '.join(RELEASES)} only")
    s = schema(RELEASES[version])
    if s.validate(doc):
        return None
    err = s.error_log[0]
    msg = _short(err.message)
    m = re.match(r"Element '([^']+)'(.*)", msg)
    if m:
        msg = f"element {m.group(1)}{m.group(2)}"
    for xs_type, hint in HINTS.items():
        if f"atomic type '{xs_type}'" in msg:
            msg = f"{msg.rstrip('.')}: {hint}"
    return f"{what} line {err.line}: {msg} (SSP {RELEASES[version]} schema)"


def check_ssd(text: str | bytes, what: str = "SystemStructure.ssd") -> None:
    """Raise ValueError naming the first schema violation of ``text`` (see
    :func:`first_violation`)."""
    why = first_violation(text.encode() if isinstance(text, str) else text, what)
    if why is not None:
        raise ValueError(why)


__all__ = ["RELEASES", "schema_dir", "schema", "first_violation", "check_ssd"]
