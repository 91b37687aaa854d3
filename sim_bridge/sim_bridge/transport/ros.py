"""rclpy backend, for a ROS 2 host with sac_eo_msgs built.

Not exercised by the test suite: rclpy cannot be installed on the machines that run it. It maps the
cyclonedds dataclasses of ``sim_bridge.msgs`` to the generated rclpy classes by field name, so the
bridge code is the same for both backends. ROS_DOMAIN_ID and the RMW's own configuration (e.g.
CYCLONEDDS_URI) decide where traffic goes; ``DdsSettings.domain_id`` is passed to rclpy.init.
"""

import collections
import dataclasses
import importlib

import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from .. import msgs
from . import STREAM_DEPTH, DdsSettings, Transport
from . import Publisher as PublisherBase
from . import Qos as QosKind
from . import Subscription as SubscriptionBase

_QOS = {
    QosKind.LATCHED: QoSProfile(
        reliability=ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.TRANSIENT_LOCAL,
        history=HistoryPolicy.KEEP_LAST,
        depth=1,
    ),
    QosKind.STREAM: QoSProfile(
        reliability=ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.VOLATILE,
        history=HistoryPolicy.KEEP_LAST,
        depth=STREAM_DEPTH,
    ),
}


def ros_class(message_class: type):
    package, _, name = msgs.ROS_TYPE_NAMES[message_class].split("/")
    return getattr(importlib.import_module(f"{package}.msg"), name)


def to_ros(message):
    ros_message = ros_class(type(message))()
    for f in dataclasses.fields(message):
        value = getattr(message, f.name)
        setattr(ros_message, f.name, to_ros(value) if dataclasses.is_dataclass(value) else value)
    return ros_message


def from_ros(ros_message, message_class: type):
    values = {}
    for f in dataclasses.fields(message_class):
        value = getattr(ros_message, f.name)
        if isinstance(f.type, type) and dataclasses.is_dataclass(f.type):
            value = from_ros(value, f.type)
        elif not isinstance(value, (str, bool, int, float)):
            value = list(value)
        values[f.name] = value
    return message_class(**values)


class RclpyPublisher(PublisherBase):
    def __init__(self, publisher):
        self._publisher = publisher

    def publish(self, message) -> None:
        self._publisher.publish(to_ros(message))

    def subscriber_count(self) -> int:
        return self._publisher.get_subscription_count()


class RclpySubscription(SubscriptionBase):
    def __init__(self, node, topic: str, message_class: type, qos: QosKind):
        self._node = node
        self._topic = topic
        self._queue: collections.deque = collections.deque()
        self._message_class = message_class
        self._subscription = node.create_subscription(
            ros_class(message_class), topic, self._queue.append, _QOS[qos]
        )

    def take(self) -> list:
        samples = []
        while self._queue:
            samples.append(from_ros(self._queue.popleft(), self._message_class))
        return samples

    def publisher_count(self) -> int:
        # Writers known to the graph on this topic (rclpy has no matched count for subscriptions).
        return self._node.count_publishers(self._topic)


class RclpyTransport(Transport):
    name = "rclpy"

    def __init__(self, settings: DdsSettings, node_name: str):
        self._context = rclpy.Context()
        rclpy.init(context=self._context, domain_id=settings.domain_id)
        self._node = rclpy.create_node(node_name, context=self._context)
        self._executor = SingleThreadedExecutor(context=self._context)
        self._executor.add_node(self._node)
        self._subscriptions: list[RclpySubscription] = []

    def publisher(self, topic: str, message_class: type, qos: QosKind) -> RclpyPublisher:
        return RclpyPublisher(self._node.create_publisher(ros_class(message_class), topic, _QOS[qos]))

    def subscription(self, topic: str, message_class: type, qos: QosKind) -> RclpySubscription:
        subscription = RclpySubscription(self._node, topic, message_class, qos)
        self._subscriptions.append(subscription)
        return subscription

    def wait(self, timeout_s: float) -> bool:
        self._executor.spin_once(timeout_sec=timeout_s)
        return any(s._queue for s in self._subscriptions)

    def close(self) -> None:
        self._executor.shutdown()
        self._node.destroy_node()
        rclpy.shutdown(context=self._context)
