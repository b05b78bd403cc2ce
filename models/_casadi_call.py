"""Calling CasADi functions without losing Ctrl-C or SIGTERM.

CasADi's Python conversion of numpy arguments catches every exception in a bare
``except`` clause; a ``KeyboardInterrupt`` raised by a signal handler while it runs is
swallowed and the call may go on with wrong arguments. :func:`call_numeric` therefore
records SIGINT/SIGTERM during the call (main thread only) and re-delivers the first one
afterwards, so the interrupt reaches the caller as usual, after a completed call.
"""

from __future__ import annotations

import signal
import threading
from collections.abc import Callable
from types import FrameType
from typing import Any

__all__ = ["call_numeric"]

_SIGNALS = (signal.SIGINT, signal.SIGTERM)


def call_numeric(fn: Callable[..., Any], *args: Any) -> Any:
    """``fn(*args)`` with SIGINT/SIGTERM deferred until the call has returned."""
    if threading.current_thread() is not threading.main_thread():
        return fn(*args)
    pending: list[int] = []

    def record(signum: int, frame: FrameType | None) -> None:
        pending.append(signum)

    previous = {s: signal.getsignal(s) for s in _SIGNALS}
    for s in _SIGNALS:
        signal.signal(s, record)
    try:
        return fn(*args)
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)
        if pending:
            signal.raise_signal(pending[0])
