"""Keep the calling thread's CPU scheduling as it was across a call into a video encoder.

SVT-AV1 (libsvtav1, LeRobot's default codec) switches the thread that opens an encoder to real-time
scheduling (SCHED_FIFO, priority 99) when the process may do so, i.e. when it runs as root, as it often
does in a container. The thread then keeps it, and every thread and process it starts afterwards
inherits it: a conversion's worker pool, a subprocess. A real-time thread that busy-waits is never
preempted by ordinary ones, so on a small machine (and where the kernel does not throttle real-time
threads) it can starve every other process, itself included when it waits on one of its own threads.
`keep_thread_scheduling` undoes the switch as soon as the encoder returns.
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from contextlib import contextmanager


def current_scheduling() -> tuple[int, int] | None:
    """(policy, priority) of the calling thread; None where the OS does not expose it."""
    if not hasattr(os, "sched_getscheduler"):
        return None
    return os.sched_getscheduler(0), os.sched_getparam(0).sched_priority


def _restore_scheduling(saved: tuple[int, int] | None) -> None:
    """Put the calling thread back to `saved` (from `current_scheduling`) if something changed it.

    Lowering a thread's own scheduling needs no privilege, so this always succeeds where it matters."""
    if saved is None or current_scheduling() == saved:
        return
    policy, priority = saved
    os.sched_setscheduler(0, policy, os.sched_param(priority))


@contextmanager
def keep_thread_scheduling() -> Iterator[None]:
    """Run the block, then give the calling thread back the scheduling it had before it."""
    saved = current_scheduling()
    try:
        yield
    finally:
        _restore_scheduling(saved)


def make_every_thread_ordinary() -> int:
    """Give every thread of this process that runs real-time (an encoder's own, or one started by a
    thread that was) ordinary scheduling back; returns how many were changed. Linux only (elsewhere 0)."""
    tasks = "/proc/self/task"
    if not hasattr(os, "sched_setscheduler") or not os.path.isdir(tasks):
        return 0
    changed = 0
    for name in os.listdir(tasks):
        tid = int(name)
        try:
            if os.sched_getscheduler(tid) in (os.SCHED_FIFO, os.SCHED_RR):
                os.sched_setscheduler(tid, os.SCHED_OTHER, os.sched_param(0))
                changed += 1
        except (ProcessLookupError, PermissionError):  # the thread ended meanwhile
            continue
    return changed
