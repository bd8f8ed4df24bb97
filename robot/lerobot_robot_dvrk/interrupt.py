"""Ctrl-C stops the arm at once, and reaches the program where it cannot break the program's own state.

LeRobot's scripts stop the robot on Ctrl-C by unwinding to `disconnect`. Python's default SIGINT
handler raises KeyboardInterrupt wherever the main thread is: inside a `queue.Queue.put` between
counting an item and waking a worker, it leaves the item unseen, and the `join` that LeRobot's dataset
writer does on the way out waits for it forever (lerobot-record hangs on Ctrl-C); in a finalizer or a
callback it is printed and lost, and the loop would go on commanding. So while the robot is connected
its own handler runs first on SIGINT and stops the servo stream. A program that handles SIGINT itself
(lerobot-rollout sets an event) gets the signal at once. Python's default handler is not called on the
first Ctrl-C: the robot's next call raises the KeyboardInterrupt instead, at a point of its own; a
second Ctrl-C raises it at once, wherever the program is (the way out of a program that never calls
the robot again).
"""

from __future__ import annotations

import os
import signal
import threading
from collections.abc import Callable

NOTICE = (
    b"Ctrl-C: the dvrk robot stopped commanding; the program stops at its next call to the robot "
    b"(Ctrl-C again to stop it now)\n"
)


class SigintStop:
    """The robot's SIGINT handler, in place from `install` until `restore`.

    Args:
        stop: stops commanding the arm; run first on every SIGINT, so it must take no lock the
            interrupted thread may hold.
    """

    def __init__(self, stop: Callable[[], None]):
        self._stop = stop
        self._previous: signal.Handlers | Callable | int | None = None
        """The handler `install` replaced (None until then)."""
        self._signals = 0
        self._owed = False

    def install(self) -> SigintStop:
        """Put the handler in place; only the main thread can, elsewhere nothing changes."""
        if threading.current_thread() is threading.main_thread():
            previous = signal.getsignal(signal.SIGINT)
            # None: a handler set outside Python; Python's own is what stands in for it
            self._previous = signal.default_int_handler if previous is None else previous
            signal.signal(signal.SIGINT, self._handle)
        return self

    def restore(self) -> None:
        """Put the handler in place before `install` back (if this one is still the one in place)."""
        in_main = threading.current_thread() is threading.main_thread()
        if in_main and self._previous is not None and signal.getsignal(signal.SIGINT) == self._handle:
            signal.signal(signal.SIGINT, self._previous)

    def take_owed(self) -> bool:
        """Whether a Ctrl-C is still to be raised as KeyboardInterrupt by the caller (once)."""
        owed, self._owed = self._owed, False
        return owed

    def _handle(self, signum: int, frame) -> None:
        self._stop()
        self._signals += 1
        previous = self._previous
        if previous == signal.SIG_IGN:  # a background job: Ctrl-C stops the arm only
            return
        if callable(previous) and previous is not signal.default_int_handler:
            previous(signum, frame)  # the program's own handler
        elif self._signals == 1:
            self._owed = True
            os.write(2, NOTICE)  # not sys.stderr: the main thread may be inside its lock
        else:
            self._owed = False
            raise KeyboardInterrupt
