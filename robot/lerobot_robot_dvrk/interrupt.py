"""Ctrl-C stops the arm at once, whatever the program does with it.

LeRobot's scripts stop the robot on Ctrl-C by unwinding to `disconnect`; a KeyboardInterrupt that lands
where Python cannot raise it (a finalizer, a callback) is printed and lost, and the loop would go on
commanding. So the robot puts its own step before the program's SIGINT handler: stop the servo stream,
then hand the signal on.
"""

from __future__ import annotations

import signal
import threading
from collections.abc import Callable


def on_sigint(stop: Callable[[], None]) -> Callable[[], None]:
    """Run `stop` first on every SIGINT, then the handler in place before; returns the function that puts
    that handler back. Only the main thread can set handlers: elsewhere nothing changes."""
    if threading.current_thread() is not threading.main_thread():
        return lambda: None
    previous = signal.getsignal(signal.SIGINT)

    def handler(signum, frame) -> None:
        stop()
        if callable(previous):
            previous(signum, frame)
        elif previous != signal.SIG_IGN:
            raise KeyboardInterrupt

    signal.signal(signal.SIGINT, handler)

    def restore() -> None:
        in_main = threading.current_thread() is threading.main_thread()
        if in_main and signal.getsignal(signal.SIGINT) is handler:
            signal.signal(signal.SIGINT, previous)

    return restore
