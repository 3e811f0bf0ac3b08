"""Shared option groups, option types and output helpers of the command line."""

from __future__ import annotations

import argparse
import json
import math
import os
import re
import sys
from pathlib import Path

from ..jsonutil import json_clean as _clean
from ..ranges import AXIAL, FRICTIONS, METHOD, Range


# -- option types: parse a value and refuse it with one line naming what is allowed ----------
def _g(x: float | None) -> str | None:
    """1e+06 -> 1e6, 0.001 -> 0.001."""
    return None if x is None else f"{x:g}".replace("e+0", "e").replace("e+", "e").replace(
        "e-0", "e-")


class Number:
    """argparse type of a finite number in a range: ``type=Number(0, None, lo_open=True)``.

    A value that is not a number, not finite or out of range is refused by the parser with one
    line "--opt: 'abc' is not a number; allowed: > 0" (exit 2), before any work starts.
    """

    def __init__(self, lo: float | None = None, hi: float | None = None, *,
                 lo_open: bool = False, hi_open: bool = False, integer: bool = False,
                 unit: str = ""):
        self.lo, self.hi, self.lo_open, self.hi_open = lo, hi, lo_open, hi_open
        self.integer, self.unit = integer, unit
        self.__name__ = "integer" if integer else "number"  # argparse's name of the type

    @classmethod
    def of(cls, r: Range) -> Number:
        """The type of a row of :mod:`fmu_drill.ranges` (its bounds; an infinite one is none)."""
        return cls(r.lo if math.isfinite(r.lo) else None, r.hi if math.isfinite(r.hi) else None,
                   lo_open=r.lo_open, hi_open=r.hi_open, integer=r.integer,
                   unit="" if r.unit in ("", "1") else r.unit)

    @property
    def allowed(self) -> str:
        lo, hi = _g(self.lo), _g(self.hi)
        if lo is not None and hi is not None:
            text = (f"in {'(' if self.lo_open else '['}{lo}, {hi}"
                    f"{')' if self.hi_open else ']'}")
        elif lo is not None:
            text = f"{'>' if self.lo_open else '>='} {lo}"
        elif hi is not None:
            text = f"{'<' if self.hi_open else '<='} {hi}"
        else:
            text = "any finite value"
        text = ("an integer " if self.integer else "") + text
        return text + (f" {self.unit}" if self.unit else "")

    def contains(self, v: float) -> bool:
        if self.lo is not None and (v <= self.lo if self.lo_open else v < self.lo):
            return False
        return not (self.hi is not None and (v >= self.hi if self.hi_open else v > self.hi))

    def __call__(self, text: str):
        try:
            v = int(text) if self.integer else float(text)
        except (TypeError, ValueError):
            what = "an integer" if self.integer else "a number"
            raise argparse.ArgumentTypeError(
                f"{text!r} is not {what}; allowed: {self.allowed}") from None
        if not math.isfinite(v):
            raise argparse.ArgumentTypeError(f"{text!r} is not finite; allowed: {self.allowed}")
        if not self.contains(v):
            raise argparse.ArgumentTypeError(
                f"{text!r} is out of range; allowed: {self.allowed}")
        return v

    def __repr__(self) -> str:
        return f"Number({self.allowed})"


POSITIVE = Number(0.0, None, lo_open=True)


class OutFile:
    """argparse type of an output file: a file name ending in one of ``suffixes`` (not a
    folder) in an existing, writable folder. The file is written only when the command
    succeeds (:class:`Outputs`)."""

    def __init__(self, *suffixes: str):
        self.suffixes = tuple(s.lower() for s in suffixes)
        self.__name__ = "output file"

    @property
    def allowed(self) -> str:
        return ("a file name ending in " + " or ".join(self.suffixes)
                + " in an existing folder")

    def __call__(self, text: str) -> str:
        p = Path(text)
        if not text:
            raise argparse.ArgumentTypeError(f"{text!r} is empty; allowed: {self.allowed}")
        if text.endswith(("/", os.sep)) or p.is_dir():
            raise argparse.ArgumentTypeError(f"{text!r} is a folder; allowed: {self.allowed}")
        if p.suffix.lower() not in self.suffixes:
            raise argparse.ArgumentTypeError(
                f"{text!r} does not end in {' or '.join(self.suffixes)}; allowed: "
                f"{self.allowed}")
        folder = p.parent
        if not folder.is_dir():
            raise argparse.ArgumentTypeError(
                f"{text!r}: the folder {str(folder)!r} does not exist; allowed: {self.allowed}")
        if not os.access(folder, os.W_OK):
            raise argparse.ArgumentTypeError(f"{text!r}: the folder {str(folder)!r} is not "
                                             "writable")
        if p.exists() and not p.is_file():
            raise argparse.ArgumentTypeError(f"{text!r} exists and is not a regular file")
        return text


class OutDir:
    """argparse type of an output folder: an existing folder, or a new one in an existing
    folder (not a file)."""

    __name__ = "output folder"
    allowed = "a folder, existing or new in an existing folder"

    def __call__(self, text: str) -> str:
        p = Path(text)
        if not text:
            raise argparse.ArgumentTypeError(f"{text!r} is empty; allowed: {self.allowed}")
        if p.exists() and not p.is_dir():
            raise argparse.ArgumentTypeError(f"{text!r} is a file; allowed: {self.allowed}")
        if not p.exists() and not p.resolve().parent.is_dir():
            raise argparse.ArgumentTypeError(
                f"{text!r}: the folder {str(p.resolve().parent)!r} does not exist; allowed: "
                f"{self.allowed}")
        return text


class InFile:
    """argparse type of an input file: an existing, non-empty regular file ending in one of
    ``suffixes``; its content is checked where it is read (FileFormatError)."""

    def __init__(self, *suffixes: str):
        self.suffixes = tuple(s.lower() for s in suffixes)
        self.__name__ = "input file"

    @property
    def allowed(self) -> str:
        return "an existing file ending in " + " or ".join(self.suffixes)

    def __call__(self, text: str) -> str:
        p = Path(text)
        if not text:
            raise argparse.ArgumentTypeError(f"{text!r} is empty; allowed: {self.allowed}")
        if not p.exists():
            raise argparse.ArgumentTypeError(f"{text!r}: no such file; allowed: {self.allowed}")
        if p.is_dir():
            raise argparse.ArgumentTypeError(f"{text!r} is a folder; allowed: {self.allowed}")
        if p.suffix.lower() not in self.suffixes:
            raise argparse.ArgumentTypeError(
                f"{text!r} does not end in {' or '.join(self.suffixes)}; allowed: "
                f"{self.allowed}")
        if not p.is_file():
            raise argparse.ArgumentTypeError(f"{text!r} is not a regular file")
        if p.stat().st_size == 0:
            raise argparse.ArgumentTypeError(f"{text!r} is empty; allowed: {self.allowed}")
        return text


class InDir:
    """argparse type of an existing input folder holding the named files."""

    def __init__(self, *names: str):
        self.names = names
        self.__name__ = "input folder"

    @property
    def allowed(self) -> str:
        return "an existing folder with " + ", ".join(self.names)

    def __call__(self, text: str) -> str:
        p = Path(text)
        if not text:
            raise argparse.ArgumentTypeError(f"{text!r} is empty; allowed: {self.allowed}")
        if not p.is_dir():
            what = "is a file" if p.exists() else "no such folder"
            raise argparse.ArgumentTypeError(f"{text!r}: {what}; allowed: {self.allowed}")
        missing = [n for n in self.names if not (p / n).is_file()]
        if missing:
            raise argparse.ArgumentTypeError(
                f"{text!r}: no {', '.join(missing)} in it (build them with `fmu-drill build "
                f"--out {text}`); allowed: {self.allowed}")
        return text


class Preset:
    """argparse type of a preset: a name of ``fmu-drill presets`` or, explicitly, a path to a
    ``.toml`` file (ending in .toml). Anything else is refused with the list of names."""

    __name__ = "preset"

    @property
    def allowed(self) -> str:
        from ..physics.coupled import list_presets

        names = ", ".join(n for n, _ in list_presets()) or "(none found)"
        return f"one of {names}, or a path to a .toml file"

    def __call__(self, text: str) -> str:
        from ..errors import ParameterError
        from ..physics.coupled import preset_path

        try:
            preset_path(text)
        except ParameterError:
            p = Path(text)
            what = ("empty" if not text else "no such file" if text.endswith(".toml") else
                    "is a folder" if p.is_dir() else "not a preset")
            raise argparse.ArgumentTypeError(
                f"{text!r}: {what}; allowed: {self.allowed}") from None
        return text


class Patterns:
    """argparse type of comma-separated glob patterns ('instance.variable'), none empty."""

    __name__ = "patterns"
    allowed = "comma-separated 'instance.variable' patterns, e.g. drillbit.*,topdrive.omega_top"

    def __call__(self, text: str) -> str:
        parts = [p.strip() for p in str(text).split(",")]
        if not text.strip() or not all(parts):
            raise argparse.ArgumentTypeError(f"{text!r} has an empty pattern; allowed: "
                                             f"{self.allowed}")
        return text


class NumberList:
    """argparse type of comma-separated numbers, each allowed by ``item`` (a Number)."""

    def __init__(self, item: Number):
        self.item = item
        self.__name__ = "number list"

    @property
    def allowed(self) -> str:
        return f"comma-separated numbers, each {self.item.allowed}"

    def __call__(self, text: str) -> list:
        parts = [x for x in str(text).split(",") if x.strip()]
        if not parts:
            raise argparse.ArgumentTypeError(f"{text!r} is empty; allowed: {self.allowed}")
        try:
            return [self.item(x.strip()) for x in parts]
        except argparse.ArgumentTypeError:
            raise argparse.ArgumentTypeError(
                f"{text!r} is not allowed; allowed: {self.allowed}") from None


class Named:
    """argparse type of a name from a list known at run time (e.g. string presets)."""

    def __init__(self, what: str, names):
        self.what, self.names = what, names
        self.__name__ = what

    @property
    def allowed(self) -> str:
        return "one of " + (", ".join(self.names()) or "(none found)")

    def __call__(self, text: str) -> str:
        if text not in self.names():
            raise argparse.ArgumentTypeError(f"{text!r} is not a {self.what}; allowed: "
                                             f"{self.allowed}")
        return text


class Text:
    """argparse type of a text with a required form (a full-match regular expression); its
    meaning is checked after parsing, before any work. ``bad``: examples it refuses (the
    bad-input tests use them)."""

    def __init__(self, pattern: str, allowed: str, bad: tuple[str, ...]):
        self.regex = re.compile(pattern)
        self.allowed, self.bad = allowed, bad
        self.__name__ = "text"

    def __call__(self, text: str) -> str:
        if not self.regex.fullmatch(text):
            raise argparse.ArgumentTypeError(f"{text!r} is not of the form {self.allowed}")
        return text


def _string_presets() -> list[str]:
    from ..physics.string import strings_dir

    d = strings_dir()
    return sorted(f.stem for f in d.glob("*.toml")) if d.is_dir() else []


class StringPreset(Named):
    """argparse type of a string preset: a listed name (models/presets/strings) or,
    explicitly, a path to a ``.toml`` file that exists."""

    def __init__(self):
        super().__init__("string preset", _string_presets)

    @property
    def allowed(self) -> str:
        return super().allowed + ", or a path to a .toml file"

    def __call__(self, text: str) -> str:
        if text.endswith(".toml"):
            p = Path(text)
            if not p.is_file():
                raise argparse.ArgumentTypeError(
                    f"{text!r}: {'is a folder' if p.is_dir() else 'no such file'}; allowed: "
                    f"{self.allowed}")
            return text
        return super().__call__(text)


def _laws() -> list[str]:
    from ..physics.laws import laws

    return list(laws())


PRESET = Preset()
STRING_PRESET = StringPreset()
LAW = Named("bit-rock law", _laws)
NPZ_OUT = OutFile(".npz")
PLOT_OUT = OutFile(".png", ".pdf", ".svg")
JSON_OUT = OutFile(".json")


def time_grid(t_end, step, step_lo: float, step_hi: float,
              t_max: float = 1e5) -> tuple[float, float, int]:
    """(t_end [s], step [s], number of steps) of a fixed-step run: t_end in (0, t_max], step
    in [step_lo, step_hi], t_end a whole number of steps; else a ParameterError naming it."""
    from ..errors import ParameterError, check_finite

    t_end = check_finite("t-end", t_end)
    if not 0 < t_end <= t_max:
        raise ParameterError("t-end", t_end, f"in (0, {t_max:g}] s")
    step = check_finite("step", step)
    if not step_lo <= step <= step_hi:
        raise ParameterError("step", step, f"in [{step_lo:g}, {step_hi:g}] s")
    n = round(t_end / step)
    if n < 1 or abs(n * step - t_end) > 1e-9 * t_end:
        raise ParameterError("t-end", t_end, f"a positive multiple of the step {step:g} s")
    return t_end, step, n


def method_numerics(args) -> tuple[str, ...]:
    """The options that tune the friction treatment ``args.method`` (the suspects of a
    numerical failure such as Zeno behaviour)."""
    return {"switch": ("method", "eta", "tau_s", "h"), "smooth": ("method", "eps", "h")}.get(
        getattr(args, "method", None) or "filippov", ("h",))


# -- outputs: written under a temporary name, renamed when the command succeeds --------------
class Outputs:
    """``with Outputs() as out: tr.save(out.path(args.out))``: each path handed out is a
    temporary name in the same folder (same suffix); when the block ends without an error
    every file is renamed to its final name, else every temporary file is removed. So a
    failure leaves no partial output behind."""

    def __init__(self):
        self._pending: list[tuple[Path, Path]] = []

    def path(self, final) -> str:
        final = Path(final)
        tmp = final.with_name(f".{final.stem}.part-{os.getpid()}-{len(self._pending)}"
                              f"{final.suffix}")
        self._pending.append((tmp, final))
        return str(tmp)

    def __enter__(self) -> Outputs:
        return self

    def __exit__(self, et, exc, tb) -> bool:
        if exc is None:
            for tmp, final in self._pending:
                if tmp.exists():
                    os.replace(tmp, final)
        else:
            for tmp, _ in self._pending:
                if tmp.is_dir():
                    import shutil

                    shutil.rmtree(tmp, ignore_errors=True)
                else:
                    tmp.unlink(missing_ok=True)
        return False



def add_axial_options(p: argparse.ArgumentParser, *, t_end: float = 400.0) -> None:
    g = p.add_argument_group("axial equation (27)-(28), dimensionless (MODEL.md section 3)")
    g.add_argument("--tau", type=Number.of(AXIAL["tau"]), required=True,
                   help=AXIAL["tau"].help())
    g.add_argument("--lambda", dest="lambda_", type=Number.of(AXIAL["lambda_"]), required=True,
                   help=AXIAL["lambda_"].help())
    g.add_argument("--v0", type=Number.of(AXIAL["v0"]), required=True, help=AXIAL["v0"].help())
    g.add_argument("--method", choices=FRICTIONS, default="filippov",
                   help="friction treatment: exact Filippov (default), switch model, arctan")
    for name, opt in (("eps", "--eps"), ("eta", "--eta"), ("tau_s", "--tau-s"), ("h", "--h")):
        g.add_argument(opt, dest=name, type=Number.of(METHOD[name]),
                       default=METHOD[name].default, help=METHOD[name].help())
    g.add_argument("--t-end", dest="t_end", type=Number(0.0, 1e7, lo_open=True), default=t_end,
                   help=f"end of the integration in (0, 1e7] (default {t_end:g})")
    g.add_argument("--w1-0", dest="w1_0", type=Number(), default=None,
                   help="initial w1(0); default: constraint (34) w1(0) = -int w2 (I = 0)")


def axial_from_args(args):
    from ..physics.axial import AxialParams, MethodOptions

    params = AxialParams(args.tau, args.lambda_, args.v0)
    opts = MethodOptions(method=args.method, h=args.h, eps=args.eps, eta=args.eta,
                         tau_s=args.tau_s)
    return params, opts


def print_json(obj: dict | list) -> None:
    """One JSON object (or list) on stdout (non-finite numbers become null)."""
    json.dump(_clean(obj), sys.stdout, allow_nan=False)
    sys.stdout.write("\n")


def print_table(obj: dict) -> None:
    w = max(len(k) for k in obj)
    for k, v in obj.items():
        if isinstance(v, float):
            v = f"{v:.10g}"
        print(f"{k:<{w}}  {v}")
