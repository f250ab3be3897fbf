"""SIGINT, SIGTERM and SIGHUP during a run on hardware, and the stop they cannot cancel.

- `raise_on_signals()` (the scope of a hardware session) makes each of the
  three signals raise `Interrupted`, a KeyboardInterrupt that names its
  signal (repeats within `REPEAT_WINDOW_S` of the first are only recorded):
  the run unwinds through the transports' safe stop exactly as on
  Ctrl-C, and the command exits with 128 + the signal's number (130, 143,
  129) and its name.
- `deferred_signals()` (the scope of a safe stop) only records them: no
  burst of interrupts can cut the stop short. When the outermost deferral
  ends the previous handlers are back, and the first signal that came is
  delivered to them again (so it still ends the program), unless the caller
  asks to drop it because an interrupt is already unwinding.

Signal handlers belong to the main thread: elsewhere both do nothing (the
main thread's handlers then stay in force). The handlers are process-wide by
nature, so the deferral's state is this module's.
"""

import contextlib
import signal
import threading
import time

SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)


class Interrupted(KeyboardInterrupt):
    """The run was ended by a signal (Ctrl-C, SIGTERM, SIGHUP)."""

    def __init__(self, signum: int):
        self.signum = signum
        super().__init__(signal.Signals(signum).name)

    @property
    def exit_code(self) -> int:
        return 128 + self.signum

    @property
    def reason(self) -> str:
        name = signal.Signals(self.signum).name
        return "interrupted (SIGINT)" if self.signum == signal.SIGINT else f"terminated by {name}"


# The signals raised in the current `raise_on_signals` scope, first first,
# and those of the last scope that ended. A signal's exception can surface as
# another error: raised while a C extension converts arguments, pybind
# reports a TypeError instead; the transport (within the scope) asks
# `raised_signal()`, the command (after it) `last_scope_signal()`, to still
# name the signal.
_RAISED: list[int] = []
_LAST_SCOPE: list[int] = []


# Repeats of a signal within this time of the first (a burst of Ctrl-C, a
# supervisor's SIGTERM then SIGINT) only add to `_RAISED`: the run is already
# unwinding, and an exception raised again could cut its unwinding short
# anywhere (in contextlib's code between two cleanups, say). A later one,
# a person pressing Ctrl-C again, raises again.
REPEAT_WINDOW_S = 0.5
_FIRST_AT = [0.0]


def _raise(signum, frame):
    now = time.monotonic()
    if _RAISED and now - _FIRST_AT[0] < REPEAT_WINDOW_S:
        _RAISED.append(signum)
        return
    if not _RAISED:
        _FIRST_AT[0] = now
    _RAISED.append(signum)
    raise Interrupted(signum)


def raised_signal() -> Interrupted | None:
    """The first signal raised in the current scope, as its Interrupted, or None."""
    return Interrupted(_RAISED[0]) if _RAISED else None


def last_scope_signal() -> Interrupted | None:
    """The first signal raised in the last scope that ended, or None."""
    return Interrupted(_LAST_SCOPE[0]) if _LAST_SCOPE else None


class _Deferral:
    """Nesting depth, the handlers it replaced and the signals it recorded."""

    def __init__(self):
        self.depth = 0
        self.previous: dict = {}
        self.pending: list[int] = []

    def record(self, signum, frame) -> None:
        self.pending.append(signum)

    def drop(self) -> None:
        """Forgets the signals recorded so far."""
        self.pending = []


_DEFERRAL = _Deferral()


def _in_main_thread() -> bool:
    return threading.current_thread() is threading.main_thread()


@contextlib.contextmanager
def raise_on_signals():
    """Within: SIGINT, SIGTERM and SIGHUP raise Interrupted (main thread only)."""
    if not _in_main_thread():
        yield
        return
    _RAISED.clear()
    _LAST_SCOPE.clear()
    previous = {s: signal.signal(s, _raise) for s in SIGNALS}
    try:
        yield
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)
        _LAST_SCOPE[:] = _RAISED
        _RAISED.clear()


@contextlib.contextmanager
def deferred_signals():
    """Within: the three signals are recorded, then delivered at the end.

    The context's value has `drop()`: call it to discard what was recorded
    (an interrupt is already on its way up).
    """
    state = _DEFERRAL
    if not _in_main_thread():
        yield state
        return
    if state.depth == 0:
        state.pending = []
        state.previous = {s: signal.signal(s, state.record) for s in SIGNALS}
    state.depth += 1
    try:
        yield state
    finally:
        state.depth -= 1
        if state.depth == 0:
            for s, handler in state.previous.items():
                signal.signal(s, handler)
            pending, state.pending = state.pending, []
            if pending:
                signal.raise_signal(pending[0])
