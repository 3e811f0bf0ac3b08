"""Ctrl-C and SIGTERM during a co-simulation: taken between steps, never inside an FMU.

A pythonfmu FMU runs its Python slave inside a ctypes callback of the host. An exception
raised there by a signal handler (KeyboardInterrupt) cannot leave the callback: ctypes prints
"Exception ignored ...", the FMU returns a failed or half-done step, and the run ends as a
numerical failure of that FMU. :class:`DeferredSignals` replaces the SIGINT and SIGTERM
handlers for the length of a run by one that only notes the signal; the master's loop asks
:meth:`DeferredSignals.check` between steps (at most every 8192 steps of the C loop, a few ms
to a fraction of a second), which hands the signal to the handler that was installed before:
KeyboardInterrupt for Ctrl-C, whatever the program chose for SIGTERM (the command line:
"terminated", exit 143; the default: the process ends). Only the main thread can take
signals; elsewhere, and for a signal set to be ignored, nothing changes.
"""

from __future__ import annotations

import os
import signal
import threading

SIGNALS = tuple(s for s in (getattr(signal, "SIGINT", None), getattr(signal, "SIGTERM", None))
                if s is not None)


class DeferredSignals:
    """``with DeferredSignals() as sig: ... sig.check() ...``: see the module docstring."""

    def __init__(self):
        self.pending: int | None = None
        self._prev: dict = {}

    def _note(self, signum, frame) -> None:
        if self.pending is None:
            self.pending = signum

    def start(self) -> DeferredSignals:
        """Note SIGINT and SIGTERM from now on (main thread only)."""
        if threading.current_thread() is threading.main_thread():
            for s in SIGNALS:
                prev = signal.getsignal(s)
                if prev in (signal.SIG_IGN, None):
                    continue
                self._prev[s] = prev
                signal.signal(s, self._note)
        return self

    def stop(self) -> None:
        """Put the handlers back."""
        for s, prev in self._prev.items():
            signal.signal(s, prev)
        self._prev = {}

    def check(self) -> None:
        """Hand a noted signal to the handler that was there before (it raises, or ends the
        process); nothing when no signal came."""
        if self.pending is None:
            return
        signum, self.pending = self.pending, None
        prev = self._prev.get(signum, signal.SIG_DFL)
        saved = dict(self._prev)
        self.stop()
        if callable(prev):
            prev(signum, None)  # raises (KeyboardInterrupt, ...) or returns
        else:  # SIG_DFL: as if the signal came now
            os.kill(os.getpid(), signum)
        for s in saved:  # the handler returned: keep deferring
            self._prev[s] = saved[s]
            signal.signal(s, self._note)

    def __enter__(self):
        return self.start()

    def __exit__(self, et, exc, tb):
        try:
            if et is None:
                self.check()
        finally:
            self.stop()
        return False
