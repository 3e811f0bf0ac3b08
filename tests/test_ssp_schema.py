"""Every SSP file the project writes validates against the SSP schemas (1.0.1, and 2.0, which
accepts version 1.0 files too); a user's file that violates them is refused naming the element,
before anything runs (issue 18, item 3)."""

from __future__ import annotations

import subprocess
import sys
import zipfile
from pathlib import Path

import pytest
from lxml import etree

from fmu_drill.cosim.ssp import system_description, write_ssp, write_system
from fmu_drill.cosim.ssp_reader import read_ssp
from fmu_drill.cosim.ssp_schema import first_violation, schema, schema_dir
from fmu_drill.cosim.string_system import string_starts, write_string_ssp
from fmu_drill.cosim.system import drillbit_start, topdrive_start
from fmu_drill.errors import ParameterError
from fmu_drill.physics.string import load_string_preset

SSD = "http://ssp-standard.org/SSP1/SystemStructureDescription"


def _fake_fmus(d: Path) -> Path:
    """Stand-ins for the FMU files (the writer copies them; the schema is about the .ssd)."""
    d.mkdir(exist_ok=True)
    for name in ("TopDrive", "DrillBit", "DrillString"):
        (d / f"{name}.fmu").write_bytes(b"PK stand-in " + name.encode())
    return d


def _ssd(archive: Path) -> bytes:
    with zipfile.ZipFile(archive) as z:
        return z.read("SystemStructure.ssd")


def _valid_in_both_releases(data: bytes) -> None:
    doc = etree.fromstring(data)
    assert doc.get("version") == "1.0"
    for release in ("1.0.1", "2.0"):
        s = schema(release)
        assert s.validate(doc), (release, [e.message for e in s.error_log][:3])
    assert first_violation(data) is None


def _written(tmp_path) -> dict[str, Path]:
    fmus = _fake_fmus(tmp_path / "fmus")
    two = {"topdrive": topdrive_start("softspeed", 6.283), "drillbit": drillbit_start(None)}
    preset = load_string_preset("well-j-2500")
    out = {"two FMUs (cosim --ssp, build)": write_ssp(tmp_path / "two.ssp", fmus, two, 1.5)}
    for name, off in (("string on bottom", False), ("string off bottom", True)):
        starts = string_starts(preset, "softspeed", off_bottom=off)
        out[name] = write_string_ssp(tmp_path / f"{name.replace(' ', '_')}.ssp", starts, fmus)
    out["any system"] = write_system(tmp_path / "any.ssp", {"a": fmus / "TopDrive.fmu",
                                                            "b": fmus / "DrillBit.fmu"},
                                     [("a.omega_top", "b.omega_top")], {"a": {"J": 2.0,
                                                                             "controller": 1,
                                                                             "flag": True}})
    return out


def test_every_ssp_file_the_project_writes_is_schema_valid(tmp_path):
    files = _written(tmp_path)
    for name, path in files.items():
        data = _ssd(path)
        _valid_in_both_releases(data)
        # the J well's survey and friction are among the parameters checked
        if "string" in name:
            assert b'name="survey_md_2"' in data and b"ssv:Real" in data, name


def test_the_schemas_are_package_data_with_their_license():
    d = schema_dir()
    for release in ("1.0.1", "2.0"):
        for n in ("SystemStructureDescription", "SystemStructureCommon",
                  "SystemStructureParameterValues", "SystemStructureParameterMapping",
                  "SystemStructureSignalDictionary"):
            assert (d / release / f"{n}.xsd").is_file(), (release, n)
    lic = (d / "LICENSE.txt").read_text()
    assert "BSD" in lic and "Modelica Association" in lic


def _good() -> str:
    start = {"topdrive": topdrive_start("stiff", 6.283), "drillbit": drillbit_start(None)}
    return system_description(start, 1.0)


# (case, change of the good file, words the one-line message must have)
VIOLATIONS = [
    ("connector kind", lambda t: t.replace('kind="output"', 'kind="outpt"', 1),
     ["ssd:Connector", "kind", "outpt"]),
    ("component without source",
     lambda t: t.replace('source="resources/TopDrive.fmu" ', "", 1),
     ["ssd:Component", "source"]),
    ("unknown element", lambda t: t.replace("<ssd:Connections>", "<ssd:Wires/><ssd:Connections>"),
     ["ssd:Wires"]),
    ("parameter value attribute misspelt", lambda t: t.replace('<ssv:Real value=', '<ssv:Real '
                                                               'valu=', 1),
     ["ssv:Real", "valu"]),
    ("connection without endConnector", lambda t: t.replace(' endConnector="omega_top"', "", 1),
     ["ssd:Connection", "endConnector"]),
    ("version 3.0", lambda t: t.replace('version="1.0" name="DrillingSystem"',
                                        'version="3.0" name="DrillingSystem"'),
     ["ssd:SystemStructureDescription", "version", "3.0"]),
]


@pytest.mark.parametrize("case, change, words", VIOLATIONS, ids=[v[0] for v in VIOLATIONS])
def test_a_schema_violation_is_named_by_its_element(case, change, words, tmp_path):
    text = change(_good())
    assert text != _good()
    why = first_violation(text.encode())
    assert why is not None and "\n" not in why
    for w in words:
        assert w in why, (w, why)
    # read_ssp refuses it before any FMU is looked at (the archive has none)
    p = tmp_path / "bad.ssp"
    with zipfile.ZipFile(p, "w") as z:
        z.writestr("SystemStructure.ssd", text)
    with pytest.raises(ParameterError, match="--ssp") as info:
        read_ssp(p)
    for w in words:
        assert w in str(info.value), (w, str(info.value))
    assert "FMU present" not in str(info.value)  # the schema first, the components after


def test_a_parameter_file_is_checked_against_its_schema(tmp_path):
    ssv = ('<?xml version="1.0" encoding="UTF-8"?>\n<ssv:ParameterSet xmlns:ssv='
           '"http://ssp-standard.org/SSP1/SystemStructureParameterValues" version="1.0" '
           'name="p"><ssv:Parameters><ssv:Parameter name="J"><ssv:Reel value="1.0"/>'
           '</ssv:Parameter></ssv:Parameters></ssv:ParameterSet>\n')
    (tmp_path / "p.ssv").write_text(ssv)
    _fake_fmus(tmp_path / "resources")  # the components' files exist (checked before bindings)
    text = _good().replace('</ssd:Connectors><ssd:ParameterBindings>',
                        '</ssd:Connectors><ssd:ParameterBindings><ssd:ParameterBinding '
                        'source="p.ssv"/>', 1)
    ssd = tmp_path / "SystemStructure.ssd"
    ssd.write_text(text)
    assert first_violation(ssd.read_bytes()) is None  # the .ssd itself is valid
    with pytest.raises(ParameterError, match=r"p\.ssv line 2: element ssv:Reel"):
        read_ssp(ssd)


def test_cli_refuses_a_schema_violation_in_one_line(tmp_path):
    p = tmp_path / "bad.ssp"
    with zipfile.ZipFile(p, "w") as z:
        z.writestr("SystemStructure.ssd", _good().replace('kind="input"', 'kind="in"', 1))
    r = subprocess.run([sys.executable, "-m", "fmu_drill", "cosim", "--ssp", str(p)],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 2, r.stderr
    assert len(r.stderr.strip().splitlines()) == 1 and "Traceback" not in r.stderr
    assert "--ssp" in r.stderr and "element ssd:Connector" in r.stderr, r.stderr
    assert r.stdout == ""


def test_the_writer_refuses_a_file_the_schemas_refuse(tmp_path):
    """A non-finite Real is written in XML Schema's form (NaN, INF, -INF: valid, and refused
    by the reader as not finite); an integer beyond 32 bits is no valid ssv:Integer: the
    writer refuses it naming the element, and writes nothing."""
    fmus = _fake_fmus(tmp_path / "fmus")
    files = {"a": fmus / "TopDrive.fmu"}
    for x, text in ((float("nan"), "NaN"), (float("inf"), "INF"), (-float("inf"), "-INF")):
        p = write_system(tmp_path / "f.ssp", files, [], {"a": {"J": x}})
        data = _ssd(p)
        assert f'<ssv:Real value="{text}"/>'.encode() in data and first_violation(data) is None
    with pytest.raises(ValueError, match=r"element ssv:Integer.*32-bit integer"):
        write_system(tmp_path / "big.ssp", files, [], {"a": {"n": 2 ** 32 + 4}})
    assert not (tmp_path / "big.ssp").exists() and not (tmp_path / "big.ssp.part").exists()
