"""Command line: ``fmu-drill <command> ...``. A thin shell over the library.

Each command group lives in its own module with ``register(subparsers)``; the list below is
the only place that names them. Errors in user input print one line and exit with status 2.
"""

from __future__ import annotations

import argparse
import importlib
import sys

from ..errors import ParameterError

COMMAND_MODULES = ("axial", "analyze", "coupled", "cosim", "plugins", "run", "continuation",
                   "string", "sweep")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="fmu-drill",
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


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 0
    try:
        return int(args.func(args) or 0)
    except ParameterError as exc:
        print(f"fmu-drill: error: {exc}", file=sys.stderr)
        return 2
    except (ValueError, OSError) as exc:
        print(f"fmu-drill: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
