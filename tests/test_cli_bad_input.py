"""Bad input on the command line: one line on stderr, exit status 2, no traceback, no output.

The commands and options are enumerated from the argparse parser itself, and the bad values of
each option are derived from its type (which carries the allowed range), so a new option is
covered automatically; ``test_every_option_has_bad_values`` fails for an option whose type the
table does not know. Parse-time cases run against a parser whose commands are replaced by a
guard, so a value the parser wrongly accepts fails the test at once instead of starting work.
Cases refused after parsing (corrupted files, numerical failures, conflicting options) run the
real commands; they must be refused before any long work starts.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import zipfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

import fmu_drill.cli as cli
from fmu_drill.cli.analyze import KList
from fmu_drill.cli.common import (
    InDir,
    InFile,
    Named,
    Number,
    NumberList,
    OutDir,
    OutFile,
    Patterns,
    Preset,
    Text,
)
from fmu_drill.errors import FileFormatError

# -- the parser's commands ------------------------------------------------------------------


def _leaves(parser: argparse.ArgumentParser, path=()):
    """(command path, leaf parser) of every command that runs something."""
    subs = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    if not subs:
        yield path, parser
        return
    for name, child in subs[0].choices.items():
        yield from _leaves(child, (*path, name))


REAL = cli.build_parser()
LEAVES = dict(_leaves(REAL))

# valid arguments every command needs (besides the option under test)
BASE = {("axial", "simulate"): ["--tau", "4.5", "--lambda", "10", "--v0", "1", "--t-end", "20"],
        ("analyze", "figure"): ["fig4"],
        ("coupled", "simulate"): ["--preset", "anti-resonance", "--t-end", "20"],
        ("cosim",): ["--t-end", "0.01"]}
NO_BASE = {("analyze", n) for n in ("shooting", "floquet", "dfm", "fdm", "coupled-floquet")}
NO_BASE |= {("presets",), ("build",), ("plugins",), ("laws",), ("run",), ("report",),
            ("continuation",), ("string", "run")}
BASE[("string", "modes")] = ["--preset", "well-3km"]
BASE[("well", "show")] = ["--preset", "well-j-2500"]
BASE[("well", "torque-drag")] = ["--preset", "well-j-2500"]
BASE[("stability",)] = ["--fmax", "5"]
BASE[("analyze", "stability")] = ["--fmax", "2"]
BASE[("stability-map",)] = ["--x", "rpm=50:60:2", "--y", "wob=40000:45000:2", "--fmax", "2"]
BASE[("sweep",)] = ["coupled", "--grid", "omega0=1:2:2", "--t-end", "1"]
BASE[("regime-map",)] = ["{root}/sweep.jsonl"]  # placeholders: files of the fixture


def _base(cmd, files) -> list[str]:
    """The valid base arguments of ``cmd`` with the fixture's files filled in."""
    return [a.format(root=files.root) for a in BASE.get(cmd, [])]


def _options(parser):
    return [a for a in parser._actions if not isinstance(a, argparse._HelpAction)]


def _guarded_parser():
    """The real parser with every command replaced by a guard: parsing only."""
    parser = cli.build_parser()

    def guard(args):
        raise AssertionError(f"the parser accepted a bad value; work started: {vars(args)}")

    stack = [parser]
    while stack:
        p = stack.pop()
        if "func" in p._defaults:
            p._defaults["func"] = guard
        for a in p._actions:
            if isinstance(a, argparse._SubParsersAction):
                stack.extend(a.choices.values())
    return parser


GUARDED = _guarded_parser()


# -- input files: real formats, then broken copies ------------------------------------------
@dataclass
class Files:
    root: Path

    def __getattr__(self, name):  # fs.axial_npz -> <root>/axial.npz
        stem, ext = name.rsplit("_", 1)
        return str(self.root / f"{stem}.{ext}")


def _axial_trajectory(path):
    from fmu_drill.numerics.trajectory import EVENT_DTYPE, Trajectory
    from fmu_drill.physics.axial import AxialParams, MethodOptions

    n = 50
    t = np.linspace(0.0, 5.0, n)
    y = np.column_stack([np.sin(t), np.cos(t)])
    hist = (np.linspace(-4.5, 0, 10), np.zeros(10), np.zeros(10), np.zeros(10))
    Trajectory(AxialParams(4.5, 10.0, 1.0), MethodOptions(), t, y, y.copy(), y.copy(),
               np.zeros(n, int), np.zeros(0, EVENT_DTYPE), hist, 0.0, n, 0.0, True).save(path)
    assert Trajectory.load(path).t.size == n


def _coupled_trajectory(path):
    from fmu_drill.numerics.coupled_trajectory import EVENT_DTYPE, CoupledTrajectory
    from fmu_drill.physics.coupled import DimParams

    n = 40
    t = np.linspace(0.0, 4.0, n)
    y = np.zeros((n, 6))
    col = np.zeros(n)
    CoupledTrajectory(DimParams(4, 100.0, 1.0, 0.3, 1.0, 1.0),
                      {"h": 0.01, "eps": 1e3, "eta": 1e-4, "tau_s": 1e-3, "frozen": False},
                      t, y, y.copy(), y.copy(), np.zeros(n, int), col + 1.5, col, col, col,
                      col, col, np.zeros(0, EVENT_DTYPE),
                      (np.linspace(-3, 0, 5), np.zeros((5, 4)), np.zeros((5, 2))), n, 0.0,
                      0).save(path)
    assert CoupledTrajectory.load(path).t.size == n


def _flip(data: bytes, pos: int) -> bytes:
    b = bytearray(data)
    b[pos] ^= 0x10
    return bytes(b)


def _fake_fmus(folder: Path, how: str) -> str:
    """A folder with DrillBit.fmu and TopDrive.fmu, both broken in the same way."""
    folder.mkdir()
    for name in ("DrillBit", "TopDrive"):
        f = folder / f"{name}.fmu"
        with zipfile.ZipFile(f, "w", zipfile.ZIP_DEFLATED) as z:
            z.writestr("modelDescription.xml", '<?xml version="1.0"?>\n<fmiModelDescription '
                       'fmiVersion="2.0" modelName="x" guid="{0}"/>\n' + " " * 2000)
            z.writestr("binaries/linux64/x.so", np.random.default_rng(1).bytes(4000))
        data = f.read_bytes()
        if how == "truncated":
            f.write_bytes(data[: len(data) // 2])
        elif how == "bit-flipped":
            f.write_bytes(_flip(data, 200))  # inside the compressed model description
        elif how == "empty":
            f.write_bytes(b"")
        elif how == "not-an-fmu":
            with zipfile.ZipFile(f, "w") as z:
                z.writestr("readme.txt", "hello")
    return str(folder)


@pytest.fixture(scope="module")
def files(tmp_path_factory) -> Files:
    root = tmp_path_factory.mktemp("inputs")
    fs = Files(root)
    _axial_trajectory(fs.axial_npz)
    _coupled_trajectory(fs.coupled_npz)
    for kind in ("axial", "coupled"):
        data = Path(getattr(fs, f"{kind}_npz")).read_bytes()
        Path(getattr(fs, f"{kind}_truncated_npz")).write_bytes(data[: len(data) // 2])
        Path(getattr(fs, f"{kind}_flipped_npz")).write_bytes(_flip(data, len(data) // 2))
    np.savez(fs.plain_npz, a=np.arange(3))
    Path(fs.empty_npz).write_bytes(b"")
    Path(fs.text_npz).write_text("not an archive\n")
    (root / "folder.npz").mkdir()
    for how in ("truncated", "bit-flipped", "empty", "not-an-fmu"):
        _fake_fmus(root / f"fmus-{how}", how)
    (root / "no-fmus").mkdir()
    Path(fs.broken_toml).write_text("[params\nn = = 4\n")
    Path(fs.wrong_toml).write_text('[preset]\nkind = "si"\n[params]\nfoo = 1\n')
    Path(fs.file_txt).write_text("a file\n")
    Path(fs.sweep_jsonl).write_text('{"sweep": "header"}\n')
    Path(fs.broken_ssd).write_text("<not xml")
    with zipfile.ZipFile(fs.whole_ssp, "w", zipfile.ZIP_DEFLATED) as z:
        z.writestr("SystemStructure.ssd", "<x/>" + " " * 3000)
    data = Path(fs.whole_ssp).read_bytes()
    Path(fs.truncated_ssp).write_bytes(data[: len(data) // 2])
    Path(fs.flipped_ssp).write_bytes(_flip(data, 60))
    Path(fs.binary_jsonl).write_bytes(np.random.default_rng(2).bytes(3000))
    _schema_violations(fs)
    _motor_presets(root)
    return fs


def _motor_presets(root: Path) -> None:
    """A user's string preset whose [motor] has a displacement of zero (issue 18 item 5)."""
    from fmu_drill.physics.string import strings_dir

    text = (strings_dir() / "well-3km-motor.toml").read_text()
    assert "\ndisplacement = 0.0126" in text
    (root / "motor-zero-displacement.toml").write_text(
        text.replace("\ndisplacement = 0.0126", "\ndisplacement = 0.0"))


# SSP files that violate the SSP schemas (issue 18, item 3): refused naming the element
SCHEMA_BAD = {"kind_ssp": ('kind="output"', 'kind="outpt"'),
              "nosource_ssp": ('source="resources/TopDrive.fmu" ', ""),
              "version_ssp": ('version="1.0" name=', 'version="3.0" name=')}


def _schema_violations(fs: Files) -> None:
    from fmu_drill.cosim.ssp import system_description

    good = system_description({"topdrive": {"J": 2.0}}, 1.0)
    for key, (a, b) in SCHEMA_BAD.items():
        with zipfile.ZipFile(getattr(fs, key), "w") as z:
            z.writestr("SystemStructure.ssd", good.replace(a, b, 1))


def _unwritable_dir(root: Path) -> str:
    """A folder this process cannot write: a read-only one, or for root (who writes
    anywhere on a normal file system) sysfs's /sys/kernel."""
    ro = root / "read-only"
    ro.mkdir(exist_ok=True)
    ro.chmod(0o555)
    for cand in (ro, Path("/sys/kernel")):
        try:
            (cand / ".probe").touch()
        except OSError:
            return str(cand)
        (cand / ".probe").unlink()
    pytest.fail("no unwritable folder to test with")


# -- bad values of one option, from its type --------------------------------------------------
def _number_cases(t: Number) -> list[str]:
    cases = ["abc", "", "nan", "inf", "-inf", "1e400", "0x10"]
    if t.integer:
        cases.append("2.5")
    if t.lo is not None:
        cases.append(repr(t.lo) if t.lo_open else repr(t.lo - max(1.0, abs(t.lo))))
        cases.append("-1e300")
    if t.hi is not None:
        cases.append(repr(t.hi) if t.hi_open else repr(t.hi + max(1.0, abs(t.hi))))
        cases.append("1e300")
    return [c if not (t.integer and c.endswith(".0")) else c[:-2] for c in cases]


def bad_values(action, fs: Files) -> list[str] | None:
    """Bad values of ``action`` (None: its type is unknown to this table)."""
    t = action.type
    if action.nargs == 0:  # a flag: a value given to it
        return None if action.option_strings == [] else ["FLAG=1"]
    if action.choices is not None:
        return ["nope", ""]
    if isinstance(t, Number):
        return _number_cases(t)
    if isinstance(t, OutFile):
        return [str(fs.root), str(fs.root) + "/", str(fs.root / "missing" / f"x{t.suffixes[0]}"),
                str(fs.root / "x.txt"), "", fs.axial_npz.replace(".npz", ".tmp")]
    if isinstance(t, OutDir):
        return [fs.file_txt, str(fs.root / "missing" / "sub"), ""]
    if isinstance(t, InFile):
        return [str(fs.root / "missing.npz"), str(fs.root / "folder.npz"), fs.empty_npz,
                fs.file_txt, ""]
    if isinstance(t, InDir):
        return [str(fs.root / "missing"), fs.file_txt, str(fs.root / "no-fmus"), ""]
    if isinstance(t, Preset):
        return ["nope", "../models/presets/field", str(fs.root / "missing.toml"),
                str(fs.root), "", "field.toml"]
    if isinstance(t, NumberList):
        return ["", "a", "1,x", ",", *[f"1,{v}" for v in _number_cases(t.item)[2:]]]
    if isinstance(t, Named):
        return ["nope", "", "../well-3km"]
    if isinstance(t, Patterns):
        return ["", ",", "drillbit.*,,x", " "]
    if isinstance(t, Text):
        return list(t.bad)
    if isinstance(t, KList):
        return ["a,b", "0", "1,600", "", "1;2"]
    return None


# Cases refused after parsing (the real commands run; placeholders are files of the fixture):
# (option the message must name, argv).
AX = ["axial", "simulate", "--tau", "4.5", "--lambda", "10", "--v0", "1", "--t-end", "20"]
FAKE = ["--fmus", "{root}/fmus-truncated"]
RUNTIME = [
    *[("--trajectory", ["analyze", cmd, "--trajectory", f"{{{f}}}"])
      for cmd, mine, other in (("floquet", "axial", "coupled"),
                               ("coupled-floquet", "coupled", "axial"))
      for f in (f"{mine}_truncated_npz", f"{mine}_flipped_npz", f"{other}_npz", "plain_npz",
                "text_npz")],
    *[("--fmus", ["cosim", "--t-end", "0.01", "--fmus", f"{{root}}/fmus-{how}"])
      for how in ("truncated", "bit-flipped", "empty", "not-an-fmu")],
    ("--preset", ["cosim", "--t-end", "0.01", "--preset", "{broken_toml}", *FAKE]),
    ("--preset", ["cosim", "--t-end", "0.01", "--preset", "{wrong_toml}", *FAKE]),
    ("--preset", ["cosim", "--t-end", "0.01", "--preset", "stick-slip", *FAKE]),
    ("--t-end", ["cosim", "--t-end", "0.0015", "--step", "0.001"]),
    *[("--ssp", ["cosim", "--ssp", f"{{{f}}}"])
      for f in ("broken_ssd", "whole_ssp", "truncated_ssp", "flipped_ssp", *SCHEMA_BAD)],
    ("--preset", ["coupled", "simulate", "--preset", "{broken_toml}"]),
    ("--preset", ["coupled", "simulate", "--preset", "{wrong_toml}"]),
    ("--preset", ["coupled", "simulate", "--preset", "field", "--n", "4"]),
    ("--psi", ["coupled", "simulate", "--n", "4"]),
    ("--eta", [*AX, "--method", "switch", "--eta", "10"]),
    # hostile use (issue 15, item 9): refused before any work, one line naming the option
    ("--set", ["sweep", "coupled", "--grid", "omega0=1:2:2", "--set", "h=abc"]),
    ("--set", ["sweep", "axial", "--grid", "tau=1:2:2", "--set", "method=nosuch"]),
    ("--grid", ["sweep", "axial", "--grid", "tau=1:2:1000000000"]),
    ("--grid", ["sweep", "axial", "--grid", "tau=1:2:1000", "--grid", "lambda=1:2:1001"]),
    ("--resume", ["sweep", "coupled", "--grid", "omega0=1:2:2", "--out", "{binary_jsonl}",
                  "--resume"]),
    ("sweep file", ["regime-map", "{binary_jsonl}", "--out", "{root}/map.png"]),
    *[(opt, ["cosim", "--ssp", "{broken_ssd}", opt, val])
      for opt, val in (("--controller", "stiff"), ("--algorithm", "jacobi"), ("--rpm", "60"),
                       ("--preset", "field"), ("--wob", "4e4"), ("--fmus", "{root}/no-fmus"))],
    ("--record", ["cosim", "--t-end", "0.01", "--record", "drillbit.*"]),
    ("--rpm", ["cosim", "--string", "well-3km", "--rpm", "1"]),
    ("--off-bottom", ["cosim", "--t-end", "0.01", "--off-bottom"]),
    ("--start", ["cosim", "--t-end", "0.01", "--start", "rest"]),
    ("--wob", ["cosim", "--string", "well-j-2500", "--off-bottom", "--wob", "1e4"]),
    ("--rpm", ["string", "run", "--preset", "well-3km", "--rpm", "1", "--t-end", "1"]),
    ("--keep", ["cosim", "--t-end", "5", "--keep", "1e-9"]),
    ("--record-every", ["cosim", "--t-end", "5", "--record-every", "100000"]),
    ("--keep", [*AX, "--keep", "1e-9"]),
    ("--record-every", [*AX, "--record-every", "100000"]),
    ("--keep", ["coupled", "simulate", "--preset", "anti-resonance", "--t-end", "50", "--keep",
                "1e-9"]),
    ("--count", ["string", "modes", "--preset", "well-3km", "--count", "100", "--cells", "1"]),
    ("--out", ["build", "--out", "{unwritable}"]),
    # stability (issue 17 item 8): no steady drilling, conflicting options, bad map axes
    ("--wob", ["stability", "--wob", "2e4", "--fmax", "5"]),
    ("--rotation", ["stability", "--rotation", "prescribed", "--family", "torsional"]),
    ("--rotation", ["stability", "--rotation", "dynamic", "--family", "axial"]),
    ("--x", ["stability-map", "--x", "foo=1:2:2", "--fmax", "2"]),
    ("--y", ["stability-map", "--x", "rpm=50:60:2", "--y", "rpm=40:50:2", "--fmax", "2"]),
    ("--x", ["stability-map", "--x", "rpm=50:60:500", "--fmax", "2"]),
    ("--x", ["stability-map", "--x", "rpm=50:60:0", "--fmax", "2"]),
    # the mud motor (issue 18 items 1, 5): a displacement of zero in a user's preset, --flow
    # without a motor, options a motor cannot run with (a flow < 0: the parser's cases)
    ("displacement", ["string", "run", "--preset", "{root}/motor-zero-displacement.toml",
                      "--t-end", "1"]),
    ("displacement", ["cosim", "--string", "{root}/motor-zero-displacement.toml"]),
    ("--flow", ["string", "run", "--preset", "well-3km", "--flow", "0.02", "--t-end", "1"]),
    ("--flow", ["cosim", "--t-end", "0.01", "--flow", "0.02"]),
    ("--flow", ["cosim", "--string", "well-3km-motor", "--no-motor", "--flow", "0.02"]),
    ("--off-bottom", ["string", "run", "--preset", "well-3km-motor", "--off-bottom"]),
    ("--start", ["cosim", "--string", "well-3km-motor", "--start", "rest"]),
]


def _argv(cmd, base, opt_action, value) -> list[str]:
    if not opt_action.option_strings:  # a positional: replaces the base's
        return [*cmd, value]
    opt = opt_action.option_strings[0]
    if value.startswith("FLAG="):
        return [*cmd, *base, f"{opt}={value[5:]}"]
    return [*cmd, *base, f"{opt}={value}"]


def _run(capsys, monkeypatch, parser, argv, workdir: Path):
    monkeypatch.chdir(workdir)
    monkeypatch.setattr(cli, "build_parser", lambda: parser)
    code = cli.main(argv)
    cap = capsys.readouterr()
    return code, cap.out, cap.err


def _check(code, err, argv, name, workdir: Path, inputs: Path):
    lines = err.strip("\n").split("\n")
    assert code == 2, (argv, code, err)
    assert "Traceback" not in err, err
    assert len(lines) == 1 and lines[0].startswith("fmu-drill: error: "), (argv, err)
    assert name.lstrip("-").replace("-", "") in lines[0].replace("-", "").replace("_", ""), (
        name, lines[0])
    assert list(workdir.iterdir()) == [], (argv, list(workdir.iterdir()))
    assert not [p for p in inputs.rglob("*") if ".part-" in p.name], argv


def _parse_cases():
    """(id, command, action dest) of every option of every command."""
    out = []
    for cmd, p in LEAVES.items():
        for a in _options(p):
            out.append(pytest.param(cmd, a.dest, id=" ".join(cmd) + " " +
                                    (a.option_strings or [a.dest])[0]))
    return out


def _action(cmd, dest):
    return next(a for a in _options(GUARDED_LEAVES[cmd]) if a.dest == dest)


GUARDED_LEAVES = dict(_leaves(GUARDED))


def test_every_command_has_base_arguments():
    missing = [c for c in LEAVES if c not in BASE and c not in NO_BASE]
    assert not missing, f"add valid base arguments for {missing} to BASE"


def test_every_option_has_bad_values(files):
    unknown = []
    for cmd, p in LEAVES.items():
        for a in _options(p):
            if bad_values(a, files) is None:
                unknown.append((cmd, a.option_strings or a.dest, a.type))
    assert not unknown, f"options without bad-value cases (give them a typed option): {unknown}"


def test_every_default_is_allowed():
    """The types must accept the documented defaults (else the range is wrong)."""
    for cmd, p in LEAVES.items():
        for a in _options(p):
            if isinstance(a.type, Number) and isinstance(a.default, int | float):
                assert a.type.contains(a.default), (cmd, a.dest, a.default, a.type)


@pytest.mark.parametrize("cmd, dest", _parse_cases())
def test_bad_values_are_refused_by_the_parser(cmd, dest, files, tmp_path, capsys, monkeypatch):
    action = _action(cmd, dest)
    values = bad_values(action, files)
    base = _base(cmd, files)
    for value in values:
        argv = _argv(cmd, base, action, value)
        work = tmp_path / f"w{values.index(value)}"
        work.mkdir()
        code, _out, err = _run(capsys, monkeypatch, GUARDED, argv, work)
        name = (action.option_strings or [action.dest])[0]  # a positional: its name
        _check(code, err, argv, name, work, files.root)


@pytest.mark.parametrize("cmd", list(LEAVES), ids=lambda c: " ".join(c))
def test_unknown_options_and_missing_required_ones(cmd, files, tmp_path, capsys, monkeypatch):
    code, _, err = _run(capsys, monkeypatch, GUARDED, [*cmd, *_base(cmd, files), "--bogus"],
                        tmp_path)
    _check(code, err, cmd, "bogus", tmp_path, files.root)
    required = [a for a in _options(LEAVES[cmd]) if a.required and a.option_strings]
    for a in required:
        base = _base(cmd, files)
        k = base.index(a.option_strings[0])
        code, _, err = _run(capsys, monkeypatch, GUARDED, [*cmd, *base[:k], *base[k + 2:]],
                            tmp_path)
        _check(code, err, cmd, a.option_strings[0], tmp_path, files.root)


@pytest.mark.parametrize("name, argv", RUNTIME, ids=[" ".join(a) for _, a in RUNTIME])
def test_bad_input_found_after_parsing(name, argv, files, tmp_path, capsys, monkeypatch):
    argv = [a.format(**{k: getattr(files, k) for k in ("axial_npz", "coupled_npz",
                                                          "axial_truncated_npz",
                                                          "coupled_truncated_npz",
                                                          "axial_flipped_npz",
                                                          "coupled_flipped_npz", "plain_npz",
                                                          "text_npz", "broken_toml",
                                                          "wrong_toml", "broken_ssd",
                                                          "whole_ssp", "truncated_ssp",
                                                          "flipped_ssp", "binary_jsonl",
                                                          *SCHEMA_BAD)},
                     root=files.root, unwritable=_unwritable_dir(files.root))
            for a in argv]
    code, _out, err = _run(capsys, monkeypatch, REAL, argv, tmp_path)
    _check(code, err, argv, name, tmp_path, files.root)


def test_corrupted_trajectories_name_the_option_and_the_problem(files, tmp_path, capsys,
                                                                monkeypatch):
    code, _, err = _run(capsys, monkeypatch, REAL,
                        ["analyze", "floquet", "--trajectory", files.axial_truncated_npz],
                        tmp_path)
    assert code == 2
    assert err.strip() == (f"fmu-drill: error: --trajectory {files.axial_truncated_npz}: not "
                           "an fmu-drill axial trajectory file (truncated or not a zip archive)")
    code, _, err = _run(capsys, monkeypatch, REAL,
                        ["analyze", "coupled-floquet", "--trajectory", files.axial_npz],
                        tmp_path)
    assert "an axial trajectory ('axial simulate --out')" in err


def test_zeno_is_bad_input_naming_the_parameter(files, tmp_path, capsys, monkeypatch):
    argv = ["axial", "simulate", *BASE[("axial", "simulate")], "--method", "switch", "--eta",
            "10", "--out", str(tmp_path / "z.npz")]
    code, _, err = _run(capsys, monkeypatch, REAL, argv, tmp_path)
    assert code == 2 and "--eta 10" in err and "Zeno" in err and err.count("\n") == 1
    assert not list(tmp_path.iterdir())


@pytest.mark.parametrize("kind", ["axial", "coupled"])
def test_every_bit_flip_loads_or_raises_file_format_error(kind, files):
    """Bit flips all over the file: the loader either reads it (a flip in a field nobody
    checks, e.g. a time stamp) or raises FileFormatError, never another exception."""
    from fmu_drill.numerics.coupled_trajectory import CoupledTrajectory
    from fmu_drill.numerics.trajectory import Trajectory

    cls = Trajectory if kind == "axial" else CoupledTrajectory
    data = Path(getattr(files, f"{kind}_npz")).read_bytes()
    path = files.root / f"{kind}-flip.npz"
    refused = 0
    for pos in range(0, len(data), max(1, len(data) // 400)):
        path.write_bytes(_flip(data, pos))
        try:
            cls.load(path)
        except FileFormatError:
            refused += 1
    for n in range(0, len(data), max(1, len(data) // 50)):
        path.write_bytes(data[:n])
        with pytest.raises(FileFormatError):
            cls.load(path)
    path.unlink()
    assert refused > 100


def test_a_failure_after_an_output_leaves_no_file(tmp_path, capsys, monkeypatch):
    """--out written, then --plot fails: neither file is left (written under temporary names,
    renamed only when the command succeeds)."""
    import fmu_drill.plotting as plotting

    def bad_plot(tr, path, **kw):
        Path(path).write_bytes(b"partial")
        raise OSError("disk full")

    monkeypatch.setattr(plotting, "plot_axial", bad_plot)
    argv = ["axial", "simulate", *BASE[("axial", "simulate")], "--out", str(tmp_path / "a.npz"),
            "--plot", str(tmp_path / "a.png")]
    code, _, err = _run(capsys, monkeypatch, REAL, argv, tmp_path)
    assert code == 2 and "disk full" in err and list(tmp_path.iterdir()) == []
    monkeypatch.undo()
    code, out, err = _run(capsys, monkeypatch, REAL, [*argv[:-2], "--json"], tmp_path)
    assert code == 0 and json.loads(out)["out"] == str(tmp_path / "a.npz")
    assert [p.name for p in tmp_path.iterdir()] == ["a.npz"]


NUMERIC = [(cmd, a) for cmd, p in dict(_leaves(GUARDED)).items() for a in _options(p)
           if isinstance(a.type, Number)]


@settings(max_examples=300, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(k=st.integers(0, len(NUMERIC) - 1), text=st.text(max_size=12) | st.from_regex(
    r"[-+]?[0-9.eE+-]{1,8}|[-+]?(nan|inf|infinity)", fullmatch=True), sep=st.booleans())
def test_random_strings_for_numeric_options(k, text, sep, capsys, monkeypatch, tmp_path):
    """As "--opt=TEXT" and as "--opt TEXT" (where "-1e300" must still be a value)."""
    cmd, action = NUMERIC[k]
    try:
        action.type(text)
    except argparse.ArgumentTypeError:
        pass
    else:
        assume(False)  # a valid value: not bad input
    opt = action.option_strings[0]
    argv = [*cmd, *BASE.get(cmd, []), *([opt, text] if sep else [f"{opt}={text}"])]
    code, _, err = _run(capsys, monkeypatch, GUARDED, argv, tmp_path)
    lines = err.strip("\n").split("\n")
    assert code == 2 and len(lines) == 1 and "Traceback" not in err, (argv, err)
    assert lines[0].startswith("fmu-drill: error: "), lines[0]
    if not (sep and text.startswith("-")):  # "--tau --e" may be an (ambiguous) option
        assert lines[0].startswith(f"fmu-drill: error: {opt}: "), lines[0]


# -- a few through a real process, as a user calls it -----------------------------------------
def _proc(*args, cwd):
    return subprocess.run([sys.executable, "-m", "fmu_drill", *args], capture_output=True,
                          text=True, timeout=120, cwd=cwd)


@pytest.mark.parametrize("args, needle", [
    (["axial", "simulate", "--tau", "abc", "--lambda", "10", "--v0", "1"],
     "--tau: 'abc' is not a number; allowed: in (0, 1e6]"),
    (["axial", "simulate", "--tau", "4.5", "--lambda", "10", "--v0", "1", "--t-end", "20",
      "--method", "switch", "--eta", "10"], "--eta 10"),
    (["analyze", "floquet", "--trajectory", "{axial_truncated_npz}"], "--trajectory"),
    (["cosim", "--fmus", "{root}/fmus-truncated"], "TopDrive.fmu: not an FMI 2.0 FMU"),
], ids=["non-numeric", "zeno", "truncated-npz", "truncated-fmu"])
def test_in_a_real_process(args, needle, files, tmp_path):
    args = [a.format(axial_truncated_npz=files.axial_truncated_npz, root=files.root)
            for a in args]
    r = _proc(*args, cwd=tmp_path)
    assert r.returncode == 2, r.stderr
    assert "Traceback" not in r.stderr and r.stderr.count("\n") == 1, r.stderr
    assert needle in r.stderr and r.stdout == ""
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("cmd", list(LEAVES), ids=lambda c: " ".join(c))
def test_help_of_every_command_still_works(cmd, capsys, monkeypatch, tmp_path):
    code, out, err = _run(capsys, monkeypatch, GUARDED, [*cmd, "--help"], tmp_path)
    assert code == 0 and "usage: fmu-drill" in out and err == ""
