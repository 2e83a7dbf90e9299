"""The rclpy behaviour ``sins_ukf_ros.subscription_thread`` relies on (private in part), checked on
its own so that an rclpy that changes it fails here, by name, rather than as a node that lost or
doubled messages. The node's own use of the thread is tested in test_ros_nodes.py.

Domain: test_ros_nodes.py's (this module runs at another time of the same run, in private
contexts, with nothing left over between them).
"""

from __future__ import annotations

import time

import pytest
import rclpy
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message
from ros_helpers import domain_id, ros_context, spin_until
from std_msgs.msg import String

from sins_ukf_ros.subscription_thread import NoExecutorGroup, SubscriptionThread, take_queued

pytestmark = pytest.mark.ros

DOMAIN = domain_id()
RELIABLE = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)


@pytest.fixture
def ros():
    with ros_context(DOMAIN) as (context, executor):
        yield context, executor


def _texts(raw_messages: list[bytes]) -> list[str]:
    return [deserialize_message(raw, String).data for raw in raw_messages]


def test_an_executor_leaves_out_an_entity_whose_group_refuses_it(ros):
    """rclpy builds its wait set from the entities whose callback group's ``can_execute`` allows
    them: a subscription in a :class:`NoExecutorGroup` is never waited on nor run by the executor,
    and its messages stay queued for whoever takes them (the thread)."""
    context, executor = ros
    node = rclpy.create_node("listener", context=context)
    executor.add_node(node)
    run_by_executor = []
    subscription = node.create_subscription(String, "chatter", run_by_executor.append, RELIABLE, raw=True,
                                            callback_group=NoExecutorGroup())
    publisher = node.create_publisher(String, "chatter", RELIABLE)
    assert spin_until(executor, lambda: publisher.get_subscription_count() == 1)
    for k in range(3):
        publisher.publish(String(data=f"m{k}"))
    deadline = time.monotonic() + 0.5
    while time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.05)
    assert run_by_executor == []
    assert _texts(list(take_queued(subscription, 10))) == ["m0", "m1", "m2"]
    assert list(take_queued(subscription, 10)) == []


def test_the_thread_takes_everything_in_order_in_batches_of_at_most_its_limit(ros):
    """The thread's own wait (rclpy's private ``WaitSet``, the one ``wait_for_message`` uses) wakes
    on the subscription and hands over what is queued, at most ``limit`` at a time."""
    context, executor = ros
    node = rclpy.create_node("threaded", context=context)
    executor.add_node(node)
    batches: list[list[str]] = []
    thread = SubscriptionThread(node, String, "chatter", RELIABLE, lambda raw: batches.append(_texts(raw)), 4)
    publisher = node.create_publisher(String, "chatter", RELIABLE)
    thread.start()
    try:
        assert spin_until(executor, lambda: publisher.get_subscription_count() == 1)
        for k in range(40):
            publisher.publish(String(data=f"m{k}"))
        assert spin_until(executor, lambda: sum(len(b) for b in batches) == 40, timeout_s=10.0)
    finally:
        thread.stop()
    assert [text for batch in batches for text in batch] == [f"m{k}" for k in range(40)]
    assert max(len(b) for b in batches) <= 4
    assert not thread.alive


def test_with_info_each_message_comes_with_its_middleware_stamps(ros):
    """``with_info`` (the benchmark's receiver): each message with rclpy's message info, whose
    ``source_timestamp`` (the writer's instant of publication) and ``received_timestamp`` (the
    reader's reception) are ns of the system clock, in order, between the publish call and the take:
    what bench_ros_nodes measures a latency between."""
    context, executor = ros
    node = rclpy.create_node("stamped", context=context)
    executor.add_node(node)
    taken: list[tuple[bytes, dict, int]] = []
    def take(batch: list[tuple[bytes, dict]]) -> None:
        taken.extend((raw, info, time.time_ns()) for raw, info in batch)

    thread = SubscriptionThread(node, String, "chatter", RELIABLE, take, 4, with_info=True)
    publisher = node.create_publisher(String, "chatter", RELIABLE)
    thread.start()
    try:
        assert spin_until(executor, lambda: publisher.get_subscription_count() == 1)
        before = []
        for k in range(5):
            before.append(time.time_ns())
            publisher.publish(String(data=f"m{k}"))
            time.sleep(0.01)
        assert spin_until(executor, lambda: len(taken) == 5, timeout_s=10.0)
    finally:
        thread.stop()
    assert _texts([raw for raw, _, _ in taken]) == [f"m{k}" for k in range(5)]
    for (_, info, took_ns), published_ns in zip(taken, before, strict=True):
        assert published_ns <= info["source_timestamp"] <= info["received_timestamp"] <= took_ns
