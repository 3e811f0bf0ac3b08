"""Command line: ``fmu-drill <command> ...``. A thin shell over the library.

Each command group lives in its own module with ``register(subparsers)``; the list below is
the only place that names them.

Bad input never gives a traceback: it prints one line ``fmu-drill: error: ...`` naming the
option, the value and what is allowed, and exits with status 2. That covers values the parser
refuses (:class:`Parser`, with the option types of :mod:`.common` that carry the allowed
range), ParameterError from the library (a FileFormatError names the option that gave the
file), and a numerical failure the given parameters cause (NumericalError: Zeno behaviour, a
delayed value outside the history), which names the options the user gave. Outputs are written
under a temporary name and renamed on success (:class:`.common.Outputs`). Ctrl-C prints
``fmu-drill: interrupted`` and exits 130, SIGTERM ``fmu-drill: terminated`` and 143, after
the same clean-up (no partial output file; a sweep's pool workers are stopped).
"""

from __future__ import annotations

import argparse
import importlib
import os
import re
import signal
import sys
import threading

from ..errors import FileFormatError, NumericalError, ParameterError

COMMAND_MODULES = ("axial", "analyze", "coupled", "cosim", "plugins", "laws", "run",
                   "continuation", "string", "sweep", "well", "stability")
PROG = "fmu-drill"


class Parser(argparse.ArgumentParser):
    """ArgumentParser whose errors are one line ``fmu-drill: error: --opt: ...`` (exit 2).

    Used for every sub-command (``add_subparsers`` makes its children of the same class). A
    plain ``type=float`` or ``type=int`` (e.g. an analyzer plugin's option) becomes a
    :class:`~.common.Number` (finite values only), so every numeric option answers a
    non-number in the same one-line form. ``set_defaults(func=...)`` records the parser in
    ``cli_parser`` (the options the user gave are then known for error messages).
    """

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        # "--tau -1e3" and "--w1-0 -inf" are values (argparse knows only -1 and -1.5)
        self._negative_number_matcher = re.compile(
            r"^-(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?$|^-(inf|infinity|nan)$", re.IGNORECASE)

    def add_argument(self, *args, **kwargs):
        from .common import Number

        if kwargs.get("type") is float:
            kwargs["type"] = Number()
        elif kwargs.get("type") is int:
            kwargs["type"] = Number(integer=True)
        return super().add_argument(*args, **kwargs)

    def set_defaults(self, **kwargs):
        if "func" in kwargs:
            kwargs.setdefault("cli_parser", self)
        super().set_defaults(**kwargs)

    def _get_value(self, action, arg_string):
        try:
            return super()._get_value(action, arg_string)
        except argparse.ArgumentError as exc:
            # a type function (e.g. a plugin's) that raised ParameterError: its own text
            cause = exc.__context__
            if isinstance(cause, ParameterError):
                raise argparse.ArgumentError(
                    action, f"{arg_string!r} is not allowed; allowed: {cause.allowed}") from None
            raise

    def _get_values(self, action, arg_strings):
        # argparse drops a value "--" ("--tau=--" would give tau = []): check it as a value
        if action.nargs is None and action.option_strings and arg_strings == ["--"]:
            value = self._get_value(action, "--")
            self._check_value(action, value)
            return value
        return super()._get_values(action, arg_strings)

    def error(self, message: str):
        text = " ".join(str(message).split())
        if text.startswith("argument "):
            text = text[len("argument "):]
        self.exit(2, f"{PROG}: error: {text}\n")


def build_parser() -> Parser:
    parser = Parser(
        prog=PROG,
        description="Drill-string stick-slip dynamics: the Richard-Germay-Detournay bit-rock "
        "model with delay. Dimensionless quantities follow MODEL.md (axial time tbar = "
        "tau*sqrt(n*psi)); SI quantities carry their units in the option help.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMAND_MODULES:
        try:
            mod = importlib.import_module(f"{__name__}.{name}")
        except ModuleNotFoundError as exc:  # a command group not built yet
            if exc.name != f"{__name__}.{name}":
                raise
            continue
        mod.register(sub)
    return parser


def given_options(parser: argparse.ArgumentParser | None, argv: list[str]) -> list:
    """The actions of ``parser`` that ``argv`` names (in the order of ``argv``; argparse's
    unambiguous prefixes count)."""
    if parser is None:
        return []
    actions = [a for a in parser._actions if a.option_strings]
    out = []
    for tok in argv:
        if not tok.startswith("--"):
            continue
        name = tok.split("=", 1)[0]
        hits = [a for a in actions if name in a.option_strings]
        if not hits:
            hits = [a for a in actions if any(o.startswith(name) for o in a.option_strings)]
        if len(hits) == 1 and hits[0] not in out:
            out.append(hits[0])
    return out


def _option_of_file(args, parser, exc: FileFormatError) -> str:
    """``--opt VALUE`` of the option that gave the file (or a folder holding it), else ''."""
    if parser is None:
        return ""
    target = os.path.abspath(exc.path)
    for a in parser._actions:
        v = getattr(args, a.dest, None)
        if not a.option_strings or not isinstance(v, str) or not v:
            continue
        p = os.path.abspath(v)
        if p == target or target.startswith(p.rstrip(os.sep) + os.sep):
            rel = "" if p == target else os.path.relpath(target, p) + ": "
            return f"{a.option_strings[0]} {v}: {rel}"
    return ""


def _numerical(args, parser, argv: list[str], exc: NumericalError) -> str:
    """One line for a numerical failure: the options the user gave that can cause it."""
    suspects = getattr(args, "numerics", None)
    if callable(suspects):
        suspects = suspects(args)
    given = [a for a in given_options(parser, argv) if a.nargs != 0]
    named = [a for a in given if suspects is None or a.dest in suspects] or given
    def show(v):
        return f"{v:g}" if isinstance(v, float) else str(v)

    shown = " ".join(f"{a.option_strings[0]} {show(getattr(args, a.dest))}" for a in named)
    what = " ".join(str(exc).split())
    if not shown:
        return f"the default parameters cannot be integrated ({what})"
    these = "this value" if len(named) == 1 else "these values"
    return f"{shown}: the integration cannot follow {these} ({what})"


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised like Ctrl-C so that every clean-up on the way out runs (exit 143)."""


def _on_sigterm(signum, frame):
    raise Terminated()


def _catch_sigterm():
    """Turn SIGTERM into :class:`Terminated` while a command runs (main thread only; a
    handler the host program installed is kept). Returns the previous handler, or None."""
    if threading.current_thread() is not threading.main_thread():
        return None
    prev = signal.getsignal(signal.SIGTERM)
    if prev not in (signal.SIG_DFL, None):
        return None
    signal.signal(signal.SIGTERM, _on_sigterm)
    return prev


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # --help (0) or a refused value (2, one line printed)
        return exc.code if isinstance(exc.code, int) else 2
    if not getattr(args, "func", None):
        parser.print_help()
        return 0
    leaf = getattr(args, "cli_parser", None)
    prev_term = _catch_sigterm()
    try:
        return int(args.func(args) or 0)
    except Terminated:  # SIGTERM: the same way out as Ctrl-C (partial outputs removed)
        print(f"{PROG}: terminated", file=sys.stderr)
        return 143
    except KeyboardInterrupt:  # partial outputs are removed on the way out (Outputs)
        print(f"{PROG}: interrupted", file=sys.stderr)
        return 130
    except FileFormatError as exc:
        msg = _option_of_file(args, leaf, exc) or f"{exc.path}: "
        msg += exc.problem
    except ParameterError as exc:
        msg = str(exc)
    except NumericalError as exc:
        msg = _numerical(args, leaf, argv, exc)
    except (ValueError, OSError) as exc:
        msg = str(exc)
    finally:
        if prev_term is not None:
            signal.signal(signal.SIGTERM, prev_term)
    print(f"{PROG}: error: {' '.join(msg.split())}", file=sys.stderr)
    return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
