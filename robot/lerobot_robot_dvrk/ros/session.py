"""ROS 2 nodes on one context and one spinning thread per domain, shared within a process.

The robot and the teleoperator of one LeRobot process (and the sim, the tests' clients) each own a
node; nodes on the same domain share a context and the thread that runs their callbacks, which
therefore run in the order their messages arrived, whoever subscribed: an MTM pose published before a
camera frame is in the teleoperator's hands before the frame is in the robot's. The context closes with
its last node. rclpy's signal handlers are not installed: Ctrl-C stays with the program (LeRobot's
scripts stop the robot on it).
"""

from __future__ import annotations

import atexit
import logging
import os
import queue
import threading
from collections.abc import Callable

import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions

try:  # rclpy >= 8 (Jazzy): callbacks dispatched from C++, not from the Python executor's wait loop
    from rclpy.experimental import EventsExecutor as _Executor
except ImportError:
    _Executor = SingleThreadedExecutor


logger = logging.getLogger(__name__)


def resolve_domain_id(domain_id: int | None) -> int:
    """`domain_id`, else $ROS_DOMAIN_ID, else 0 (what ROS itself uses)."""
    if domain_id is not None:
        return int(domain_id)
    return int(os.environ.get("ROS_DOMAIN_ID", "0") or 0)


class _Spinner:
    """One domain's context and the thread spinning every node on it.

    Only that thread touches the executor: adding and removing nodes, and shutting it down, are handed
    to it and run between two waits (an executor changed while another thread waits in it can fail in
    C++, and a failed shutdown aborts the process at exit).
    """

    def __init__(self, domain_id: int):
        self.domain_id = domain_id
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain_id, signal_handler_options=SignalHandlerOptions.NO)
        self.executor = _Executor(context=self.context)
        self.users = 0
        self._requests: queue.SimpleQueue[tuple[Callable[[], None], threading.Event]] = queue.SimpleQueue()
        self._stopping = False
        self._thread = threading.Thread(target=self._spin, name=f"ros-domain-{domain_id}", daemon=True)
        self._thread.start()

    def run(self, change: Callable[[], None]) -> None:
        """`change` (to the executor) run by the spinning thread, waited for; run here once it has ended."""
        if not self._thread.is_alive():
            change()
            return
        done = threading.Event()
        self._requests.put((change, done))
        self.executor.wake()
        while not done.wait(0.1):
            if not self._thread.is_alive():
                self._run_requests()
                return

    def _run_requests(self) -> None:
        while True:
            try:
                change, done = self._requests.get_nowait()
            except queue.Empty:
                return
            try:
                change()
            except Exception as err:  # noqa: BLE001 - a node already gone must not stop the others
                logger.debug("ROS executor on domain %d: %s", self.domain_id, err)
            finally:
                done.set()

    def _spin(self) -> None:
        try:
            while not self._stopping and self.context.ok():
                self._run_requests()
                try:
                    self.executor.spin_once(timeout_sec=0.05)
                except (ExternalShutdownException, rclpy.executors.ShutdownException):
                    break
        finally:
            self._run_requests()
            try:
                self.executor.shutdown(timeout_sec=0.5)
            except RuntimeError as err:
                logger.debug("ROS executor on domain %d at shutdown: %s", self.domain_id, err)
            if self.context.ok():
                rclpy.shutdown(context=self.context)

    def shutdown(self) -> None:
        self._stopping = True
        self.executor.wake()
        self._thread.join(timeout=5.0)


_LOCK = threading.Lock()
_SPINNERS: dict[int, _Spinner] = {}
_OPEN: set[RosSession] = set()


@atexit.register
def _close_open_sessions() -> None:
    """A program that ends without closing its robot still shuts its nodes down cleanly (ROS's threads
    alive at interpreter exit would abort it)."""
    for session in list(_OPEN):
        session.close()


class RosSession:
    """A node on its domain's shared context, spun until `close`."""

    def __init__(self, node_name: str, domain_id: int | None = None):
        self.domain_id = resolve_domain_id(domain_id)
        with _LOCK:
            spinner = _SPINNERS.get(self.domain_id)
            if spinner is None:
                spinner = _SPINNERS[self.domain_id] = _Spinner(self.domain_id)
            spinner.users += 1
            self._spinner = spinner
            self.context = spinner.context
            self.node = Node(node_name, context=spinner.context)
            spinner.run(lambda: spinner.executor.add_node(self.node))
            _OPEN.add(self)
        self._closed = False

    def now_ns(self) -> int:
        return self.node.get_clock().now().nanoseconds

    def close(self) -> None:
        with _LOCK:
            if self._closed:
                return
            self._closed = True
            _OPEN.discard(self)
            spinner = self._spinner
            node = self.node
            spinner.run(lambda: (spinner.executor.remove_node(node), node.destroy_node()))
            spinner.users -= 1
            if spinner.users == 0:
                del _SPINNERS[self.domain_id]
                spinner.shutdown()
