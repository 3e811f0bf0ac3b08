"""Errors raised for bad user input: always a ValueError naming the parameter and its range."""

from __future__ import annotations

import math


class ParameterError(ValueError):
    """A parameter is missing, non-finite or outside its allowed range."""

    def __init__(self, name: str, value: object, allowed: str):
        self.name, self.value, self.allowed = name, value, allowed
        super().__init__(f"{name} = {value!r} is not allowed: {name} must be {allowed}")


def check_finite(name: str, value: float) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ParameterError(name, value, "a finite real number") from None
    if not math.isfinite(v):
        raise ParameterError(name, value, "a finite real number")
    return v


def check_positive(name: str, value: float, unit: str = "") -> float:
    v = check_finite(name, value)
    if v <= 0.0:
        raise ParameterError(name, value, f"a finite number > 0{' ' + unit if unit else ''}")
    return v


def check_range(name: str, value: float, lo: float, hi: float, *, lo_open: bool = False,
                hi_open: bool = False, unit: str = "") -> float:
    v = check_finite(name, value)
    bad = (v <= lo if lo_open else v < lo) or (v >= hi if hi_open else v > hi)
    if bad:
        lb = "(" if lo_open else "["
        rb = ")" if hi_open else "]"
        raise ParameterError(name, value, f"in {lb}{lo:g}, {hi:g}{rb}{' ' + unit if unit else ''}")
    return v


def check_int(name: str, value: int, lo: int, hi: int) -> int:
    try:
        iv = int(value)
    except (TypeError, ValueError):
        raise ParameterError(name, value, f"an integer in [{lo}, {hi}]") from None
    if iv != value or not lo <= iv <= hi:
        raise ParameterError(name, value, f"an integer in [{lo}, {hi}]")
    return iv


class NumericalError(RuntimeError):
    """The numerics cannot follow the given parameters (Zeno behaviour, a delayed value outside
    the stored history, no root of the delay equation). The command line reports it as bad
    input (exit 2) naming the parameters the user gave; an analyzer reports it as a result that
    did not converge."""


class FileFormatError(ParameterError):
    """An input file is missing, unreadable, corrupted or of another kind.

    ``path`` is the file, ``problem`` what is wrong with it (``str(exc)`` is "path: problem");
    the command line prefixes the option that named the file.
    """

    def __init__(self, path: object, problem: str, kind: str = "file"):
        self.path, self.problem, self.kind = str(path), problem, kind
        self.name, self.value, self.allowed = kind, str(path), f"a readable {kind}"
        ValueError.__init__(self, f"{path}: {problem}")


def _describe(exc: BaseException) -> str:
    """A short cause of a failed read (the exception's own text, on one line)."""
    import zipfile
    import zlib

    text = " ".join(str(exc).split())
    if isinstance(exc, zipfile.BadZipFile):
        if "CRC" in text:
            return "corrupted data: " + text
        return "truncated or not a zip archive"
    if isinstance(exc, zlib.error):
        return "corrupted compressed data"
    if isinstance(exc, EOFError):
        return "truncated data"
    if isinstance(exc, KeyError):
        return f"an entry is missing ({text.strip(chr(39))})"
    if type(exc).__name__ == "JSONDecodeError":
        return "corrupted metadata"
    if isinstance(exc, ValueError) and "pickle" in text:
        return "not an archive of plain arrays"
    return f"corrupted ({type(exc).__name__}: {text})"[:200]


def _read_errors() -> tuple:
    import struct
    import zipfile
    import zlib

    return (OSError, EOFError, ValueError, KeyError, IndexError, TypeError, AttributeError,
            RuntimeError, NotImplementedError, SyntaxError, zipfile.BadZipFile, zlib.error,
            struct.error)


def check_input_file(path: object, kind: str) -> None:
    """Raise FileFormatError if ``path`` is not an existing, non-empty regular file."""
    import os

    p = os.fspath(path)
    if not os.path.exists(p):
        raise FileFormatError(path, "no such file", kind)
    if os.path.isdir(p):
        raise FileFormatError(path, f"is a directory, not {kind}", kind)
    if not os.path.isfile(p):
        raise FileFormatError(path, f"not a regular file, not {kind}", kind)
    if os.path.getsize(p) == 0:
        raise FileFormatError(path, f"not {kind} (empty file)", kind)


class reading:  # noqa: N801 - used as ``with reading(path, kind):``
    """Context of reading ``path``: any read, decode or layout error inside becomes one
    :class:`FileFormatError` "path: not <kind> (cause)". Checks first that the file exists,
    is a regular file and is not empty. ``broad``: any Exception counts as a bad file (for
    readers such as fmpy's that raise plain Exception)."""

    def __init__(self, path: object, kind: str, *, broad: bool = False):
        self.path, self.kind, self.broad = path, kind, broad

    def __enter__(self):
        check_input_file(self.path, self.kind)
        return self

    def fail(self, cause: str) -> FileFormatError:
        return FileFormatError(self.path, f"not {self.kind} ({cause})", self.kind)

    def __exit__(self, et, exc, tb):
        if exc is None or isinstance(exc, FileFormatError):
            return False
        if isinstance(exc, ParameterError):  # values in the file outside their ranges
            raise self.fail(str(exc)) from None
        if isinstance(exc, PermissionError):
            raise FileFormatError(self.path, "cannot be read (permission denied)",
                                  self.kind) from None
        if isinstance(exc, _read_errors()) or (self.broad and isinstance(exc, Exception)):
            raise self.fail(_describe(exc)) from None
        return False


def npz_kind(files) -> str:
    """What an .npz written by fmu-drill looks like from its entry names."""
    files = set(files)
    if {"hist_theta", "y", "meta"} <= files:
        return "an axial trajectory ('axial simulate --out')"
    if {"tau_n", "hist_s", "meta"} <= files:
        return "a coupled trajectory ('coupled simulate --out')"
    if "meta" in files and any("__" in f for f in files):
        return "a co-simulation record ('cosim --out')"
    return "not written by fmu-drill"
