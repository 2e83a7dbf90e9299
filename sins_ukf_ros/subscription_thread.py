"""A thread of a node's own that waits on one subscription alone: the private-rclpy part of the
estimator node, quarantined here.

Why: rclpy's executor rebuilds its wait set over all of a node's entities (a dozen for the
estimator: parameter services, ``reset``, the timer, ...) in Python at every wake-up; at 2 kHz
that cost more than the filter step. A thread that waits on ``imu/data`` alone does not.

What of rclpy's it relies on (Jazzy, rclpy 7.1), each checked by a test in
``test/test_subscription_thread.py`` that fails if the behaviour changes:

- the executor leaves out of its wait set, and never runs, an entity whose callback group's
  ``can_execute`` refuses it (:class:`NoExecutorGroup`);
- ``rclpy.impl.implementation_singleton.rclpy_implementation.WaitSet`` (private: the one
  ``rclpy.wait_for_message`` uses), with ``clear_entities``, ``add_subscription``,
  ``add_guard_condition``, ``wait``, and the subscription's ``handle.take_message``;
- with Fast DDS a subscription notifies one wait set at a time, so its QoS events must be waited
  on by this same thread (an executor waiting on them left this wait deaf to the messages,
  30-150 ms each: seen).
"""

from __future__ import annotations

import atexit
import contextlib
import threading
import weakref
from collections.abc import Callable, Iterator
from typing import Any

from rclpy.callback_groups import CallbackGroup
from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.node import Node
from rclpy.qos import QoSProfile


def take_queued(subscription: Any, limit: int, with_info: bool = False) -> Iterator[Any]:
    """The messages already queued on ``subscription`` (raw bytes for a raw one), at most ``limit``,
    taken as the executor takes them but without a wait on the whole node for each. ``with_info``:
    each as ``(message, info)``, ``info`` the middleware's message info (rclpy's dict:
    ``source_timestamp``, ``received_timestamp``, ns of the system clock, ...)."""
    for _ in range(limit):
        with subscription.handle:
            taken = subscription.handle.take_message(subscription.msg_type, subscription.raw)
        if taken is None:
            return
        yield taken if with_info else taken[0]


class NoExecutorGroup(CallbackGroup):
    """The callback group of an entity that a thread of the node waits on itself: an executor
    never waits on it nor runs its callback (rclpy leaves out of its wait set whatever
    ``can_execute`` refuses)."""

    def can_execute(self, entity: Any) -> bool:
        return False

    def beginning_execution(self, entity: Any) -> bool:
        return False

    def ending_execution(self, entity: Any) -> None:
        pass


class SubscriptionThread:
    """A raw subscription of ``node`` to ``topic`` (``msg_type``, ``qos``) whose messages a thread
    takes, waiting on that subscription alone, and hands to ``handle`` as lists of what was
    queued (CDR bytes; with ``with_info``, ``(bytes, info)`` pairs as :func:`take_queued` gives them),
    at most ``limit`` at a time; ``event_callbacks`` (rclpy's) for its QoS events, run in this thread.

    The subscription (:attr:`subscription`) is in a :class:`NoExecutorGroup`, so no executor
    takes its messages too. The wait is the one ``rclpy.wait_for_message`` does (the subscription and a
    guard condition in an rcl wait set), kept for the thread's life, with the subscription's QoS
    events (incompatible QoS, ...), whose callbacks this thread runs: with Fast DDS a
    subscription notifies one wait set at a time, so an executor waiting on its events would
    leave this wait deaf to its messages (seen: 30-150 ms per message). An exception raised by
    ``handle`` is logged and raised again in whatever spins ``node``.

    An executor must support guard conditions and callback groups: rclpy's experimental
    ``EventsExecutor`` supports neither (run such a node with ``imu_thread`` false).
    """

    WAIT_TIMEOUT_NS = 200_000_000
    """Longest wait, ns: the thread notices a shut-down context within this even if no wake-up
    reaches it."""

    def __init__(self, node: Node, msg_type: Any, topic: str, qos: QoSProfile | int,
                 handle: Callable[[list[bytes]], None], limit: int,
                 event_callbacks: SubscriptionEventCallbacks | None = None, with_info: bool = False) -> None:
        # The callback only runs if an executor ignores callback groups: then it still gets there
        # (with no message info: rclpy's callback has none).
        self.subscription = node.create_subscription(msg_type, topic,
                                                     lambda data: handle([(data, {}) if with_info else data]),
                                                     qos, raw=True, callback_group=NoExecutorGroup(),
                                                     event_callbacks=event_callbacks)
        self._node, self._handle, self._limit, self._with_info = node, handle, limit, with_info
        self._stopping = threading.Event()
        self._failure: BaseException | None = None
        self._events = list(self.subscription.event_handlers)  # in its NoExecutorGroup too
        self._wake = node.create_guard_condition(lambda: None, callback_group=NoExecutorGroup())
        self._report_failure = node.create_guard_condition(self._raise_failure)
        self._thread = threading.Thread(target=self._run, daemon=True,
                                        name=f"{node.get_name()}:{self.subscription.topic_name}")
        node.context.on_shutdown(self._on_context_shutdown)

    def start(self) -> None:
        self._thread.start()
        _RUNNING_THREADS.add(self)

    def stop(self) -> None:
        """Stop and join the thread (idempotent)."""
        self._stopping.set()
        if self._thread.is_alive():
            self._wake_up()
            self._thread.join()

    @property
    def alive(self) -> bool:
        return self._thread.is_alive()

    @property
    def native_id(self) -> int | None:
        """The thread's id in the operating system (Linux: its tid; None before :meth:`start`)."""
        return self._thread.native_id

    def join(self, timeout_s: float) -> None:
        """Wait up to ``timeout_s`` for the thread to end by itself (after a failure, say)."""
        self._thread.join(timeout_s)

    def _on_context_shutdown(self) -> None:
        self._stopping.set()
        self._wake_up()

    def _wake_up(self) -> None:
        try:
            self._wake.trigger()
        except Exception:  # a guard condition gone with its node or context: the wait times out
            pass

    def _run(self) -> None:
        context = self._node.context
        try:
            wait_set = _rclpy.WaitSet(1, 1, 0, 0, 0, len(self._events), context.handle)
            while not self._stopping.is_set() and context.ok():
                # As the executor does: no handle is destroyed while it is waited on.
                with contextlib.ExitStack() as in_use:
                    for entity in (self.subscription.handle, self._wake.handle, *self._events):
                        in_use.enter_context(entity)
                    wait_set.clear_entities()
                    wait_set.add_subscription(self.subscription.handle)
                    wait_set.add_guard_condition(self._wake.handle)
                    for event in self._events:
                        event.add_to_wait_set(wait_set)
                    wait_set.wait(self.WAIT_TIMEOUT_NS)
                    if self._stopping.is_set():
                        return
                    for event in self._events:
                        taken = event.take_data() if event.is_ready(wait_set) else None
                        if taken:
                            event.callback(taken)
                taken = list(take_queued(self.subscription, self._limit, self._with_info))
                if taken:
                    self._handle(taken)
        except Exception as error:  # handed to the spinning thread below
            if self._stopping.is_set() or not context.ok():
                return  # shutting down: the handles went away under the wait
            self._failure = error
            self._node.get_logger().error(f"the {self.subscription.topic_name} thread failed: {error!r}")
            self._report_failure.trigger()

    def _raise_failure(self) -> None:
        if self._failure is not None:
            raise RuntimeError(f"the {self.subscription.topic_name} thread failed") from self._failure


_RUNNING_THREADS: weakref.WeakSet[SubscriptionThread] = weakref.WeakSet()


@atexit.register
def _stop_running_threads() -> None:
    # A daemon thread still inside rcl's wait when the interpreter finalises aborts the process
    # ("terminate called without an active exception"): stop what a program left running.
    for thread in list(_RUNNING_THREADS):
        thread.stop()
