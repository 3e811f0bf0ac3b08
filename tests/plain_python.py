"""Run a snippet as plain Python (``FMU_DRILL_NO_NUMBA=1``, the path of an FMU without its
compiled extension) and numba-compiled, each in a fresh interpreter: the lines it printed,
each read back with ``eval`` (the snippet prints ``repr`` of numbers and lists)."""

from __future__ import annotations

import os
import subprocess
import sys


def plain_and_compiled(code: str, timeout: float = 600.0) -> list[list]:
    """[lines of the plain-Python run, lines of the compiled run]."""
    out = []
    for flag in ("1", "0"):
        env = dict(os.environ, FMU_DRILL_NO_NUMBA=flag)
        r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                           env=env, check=True, timeout=timeout)
        out.append([eval(line) for line in r.stdout.splitlines()])
    return out
