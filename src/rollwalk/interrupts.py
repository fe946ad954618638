"""Ctrl-C inside numba-compiled kernels: what every kernel call site shares (no numba import here).

A Ctrl-C (SIGINT) that arrives while a compiled kernel runs does not surface as a
``KeyboardInterrupt``: the dispatcher notices the pending signal while boxing its result and
raises ``SystemError: CPUDispatcher(...) returned a result with an exception set``, with the
``KeyboardInterrupt`` as its cause, or as the cause of a ``SystemError`` of numba's own
(``_numba_unpickle returned a result with an exception set``). A closed loop that treats that
as a controller failure aborts the run instead of saving it as interrupted (exit code 1 instead
of 130), so every call site of a kernel passes such errors through :func:`reraise_interrupt`.
"""

from __future__ import annotations

from typing import NoReturn


def reraise_interrupt(error: SystemError) -> NoReturn:
    """Raise the ``KeyboardInterrupt`` that ``error`` stands for, or ``error`` itself."""
    cause = error.__cause__
    while isinstance(cause, SystemError):
        cause = cause.__cause__
    if isinstance(cause, KeyboardInterrupt):
        raise cause from None
    raise error


def caused_by_interrupt(error: BaseException, depth: int = 8) -> bool:
    """Whether a ``KeyboardInterrupt`` is in ``error``'s cause/context chain: a Ctrl-C that a
    library (numba's dispatcher or compiler) wrapped in one of its own errors. Code that turns
    errors into a fallback (the WBC's decayed torques) or a failed run must not swallow it."""
    seen = error
    for _ in range(depth):
        seen = seen.__cause__ or seen.__context__
        if seen is None:
            return False
        if isinstance(seen, KeyboardInterrupt):
            return True
    return False
