"""A wall-clock limit on a block of work that may never return (a user's policy).

The limit is a real-time interval timer (``SIGALRM``): when it expires, :class:`DeadlineError`
is raised in the thread that set it, between two Python bytecodes or out of a blocking call,
so a policy stuck in a loop or a ``sleep`` is ended and the process goes on. Signals reach the
main thread only: elsewhere (a thread of the caller's own) the block runs without a limit.
The process-pool workers, the in-process executor and Ray's workers (tasks and actor methods
alike, Ray 2.61) run their tasks on the main thread.
"""

from __future__ import annotations

import signal
import threading
from collections.abc import Iterator
from contextlib import contextmanager

from dfgrasp.errors import DeadlineError


@contextmanager
def deadline(seconds: float, what: str, hint: str = "") -> Iterator[None]:
    """Raise :class:`DeadlineError` ("``what`` ran past its wall-clock limit of ``seconds``
    s; ``hint``") if the block runs longer than ``seconds``."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def expire(signum, frame) -> None:
        raise DeadlineError(f"{what} ran past its wall-clock limit of {seconds:g} s"
                            + (f"; {hint}" if hint else ""))

    previous = signal.signal(signal.SIGALRM, expire)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)
