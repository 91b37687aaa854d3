"""rclpy backend: the bridge as an ordinary ROS 2 node, on whatever RMW rclpy runs (Fast DDS here).

Needs rclpy and the generated ``sac_eo_msgs`` (a ROS 2 host after ``colcon build``, or the PyPI
environment of ``scripts/setup-ros-venv``). The bridge code is the same for both backends: it
speaks the cyclonedds dataclasses of ``sim_bridge.msgs``. Tested end to end in
``tests/test_ros2_*.py``.

Where traffic goes: ``DdsSettings.domain_id`` is passed to rclpy.init. With the default loopback
interface the node is limited to this host (``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``, set here
before rclpy starts: the RMW's default SUBNET range sends multicast off the host). Another
interface or peers are left to the RMW's own configuration (``ROS_AUTOMATIC_DISCOVERY_RANGE``,
``ROS_STATIC_PEERS``, a Fast DDS XML profile); docs/ros2-host.md says how.

Two modes (``SAC_EO_RCLPY_RECEIVE``), the same messages on the wire:

- ``waitset`` (the default, the fast path): messages cross rcl as their CDR bytes, encoded and
  decoded by ``sim_bridge.cdr`` (the cyclonedds backend's codec, checked byte for byte against
  rosbags) through rcl's serialized-message publish and take; no generated message object is
  built. ``take`` takes what is there without blocking; ``wait`` blocks on one rcl wait set over
  the subscriptions and their events (matched, rclpy's default incompatible-QoS/type ones) only
  when nothing is, then drains each ready subscription. Events are taken and their callbacks run,
  as the executor does (untaken, Fast DDS keeps the reader's condition triggered and every wait
  returns at once).
- ``executor``: a typical rclpy node: the generated message classes both ways (mapped by field
  name), each subscription's callback appends to a queue, ``wait`` spins a SingleThreadedExecutor
  once (blocking up to its timeout) and then runs whatever else is ready without blocking.

Either way one ``wait`` hands the bridge every action that arrived, not one per call.
"""

import array
import collections
import dataclasses
import importlib
import logging
import os
import shutil
import tempfile

import numpy as np
import rclpy
import rclpy.signals
from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.executors import SingleThreadedExecutor
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from .. import cdr, msgs
from . import LATCHED_READER_DEPTH, STREAM_DEPTH, DdsSettings, Transport
from . import Publisher as PublisherBase
from . import Qos as QosKind
from . import Subscription as SubscriptionBase
from .fastdds import fastdds_profile

log = logging.getLogger("sim_bridge.transport")

_WRITER_QOS = {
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
# Readers keep everything on STREAM topics, as the cyclonedds backend's do.
_READER_QOS = {
    QosKind.LATCHED: QoSProfile(
        reliability=ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.TRANSIENT_LOCAL,
        history=HistoryPolicy.KEEP_LAST,
        depth=LATCHED_READER_DEPTH,
    ),
    QosKind.STREAM: QoSProfile(
        reliability=ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.VOLATILE,
        history=HistoryPolicy.KEEP_ALL,
        depth=STREAM_DEPTH,
    ),
}

# How the transport moves messages: "waitset" (CDR bytes through rcl, an rcl wait set: the
# default) or "executor" (generated message classes, a SingleThreadedExecutor running the
# subscriptions' callbacks, as a typical rclpy node does). SAC_EO_RCLPY_RECEIVE picks one.
RECEIVE_MODES = ("waitset", "executor")

# At most this many ready callbacks are run by one ``wait`` after the blocking spin.
_DRAIN_LIMIT = 4096


def ros_class(message_class: type):
    package, _, name = msgs.ROS_TYPE_NAMES[message_class].split("/")
    return getattr(importlib.import_module(f"{package}.msg"), name)


def _float64_array(value) -> array.array:
    if isinstance(value, np.ndarray):
        result = array.array("d")
        result.frombytes(np.ascontiguousarray(value, dtype=np.float64).tobytes())
        return result
    return array.array("d", value)


@dataclasses.dataclass(frozen=True)
class _Field:
    name: str
    nested: type | None  # a message dataclass, or None for a primitive or a sequence
    float64s: bool  # sequence<double>: handed to rclpy as array.array("d")
    sequence: bool


_FIELDS: dict[type, tuple[_Field, ...]] = {}


def _fields(message_class: type) -> tuple[_Field, ...]:
    """Per message class, once: how each field converts (by the generated class's field types)."""
    fields = _FIELDS.get(message_class)
    if fields is None:
        ros_types = ros_class(message_class).get_fields_and_field_types()
        fields = tuple(
            _Field(
                name=f.name,
                nested=f.type if isinstance(f.type, type) and dataclasses.is_dataclass(f.type) else None,
                float64s=ros_types[f.name] == "sequence<double>",
                sequence=ros_types[f.name].startswith("sequence<"),
            )
            for f in dataclasses.fields(message_class)
        )
        _FIELDS[message_class] = fields
    return fields


def to_ros(message):
    """The generated rclpy message with the values of a ``sim_bridge.msgs`` dataclass."""
    ros_message = ros_class(type(message))()
    for f in _fields(type(message)):
        value = getattr(message, f.name)
        if f.nested is not None:
            value = to_ros(value)
        elif f.float64s:
            value = _float64_array(value)
        elif f.sequence:
            value = list(value)
        setattr(ros_message, f.name, value)
    return ros_message


def from_ros(ros_message, message_class: type):
    """The ``sim_bridge.msgs`` dataclass with the values of a generated rclpy message."""
    values = {}
    for f in _fields(message_class):
        value = getattr(ros_message, f.name)
        if f.nested is not None:
            value = from_ros(value, f.nested)
        elif f.sequence:
            value = value.tolist() if isinstance(value, array.array) else list(value)
        values[f.name] = value
    return message_class(**values)


class RclpyPublisher(PublisherBase):
    def __init__(self, publisher, typed: bool):
        self._publisher = publisher
        self._typed = typed

    def publish(self, message) -> None:
        if self._typed:
            self._publisher.publish(to_ros(message))
        else:
            # bytes: rclpy publishes them as the serialized message (rcl_publish_serialized_message).
            self._publisher.publish(cdr.encode_payload(message))

    def subscriber_count(self) -> int:
        return self._publisher.get_subscription_count()

    def wait_for_acks(self, timeout_s: float) -> None:
        self._publisher.wait_for_all_acked(rclpy.duration.Duration(nanoseconds=int(timeout_s * 1e9)))


class RclpySubscription(SubscriptionBase):
    """Typed (executor mode): the callback queues generated messages, ``take`` maps them. Raw
    (wait-set mode): ``drain`` queues the CDR bytes rcl holds, ``take`` drains and decodes."""

    def __init__(self, node, topic: str, message_class: type, qos: QosKind, typed: bool):
        self._topic = topic
        self._queue: collections.deque = collections.deque()
        self._message_class = message_class
        self._typed = typed
        self._matched_total = 0
        self._event_wait_set = None
        self.malformed = 0
        # rclpy inspects the callback's signature (to tell message from message + info), and a
        # builtin method such as deque.append has none: a plain function it is.
        queue = self._queue

        def on_message(message) -> None:
            queue.append(message)

        self._subscription = node.create_subscription(
            ros_class(message_class),
            topic,
            on_message,
            _READER_QOS[qos],
            event_callbacks=SubscriptionEventCallbacks(matched=self._on_matched),
            raw=not typed,
        )
        self._context = node.context

    def _on_matched(self, status) -> None:
        self._matched_total = max(self._matched_total, status.total_count)

    def add_to_wait_set(self, wait_set) -> int:
        """Adds the rcl subscription and its event handlers (the matched event, rclpy's default
        incompatible-QoS/type ones) to an rcl wait set; returns the subscription's index there.

        The events must be waited on and taken: Fast DDS keeps the reader's status condition
        triggered while a matched (or other) status is untaken, and an rcl wait over the
        subscription alone then returns at once, every time (a busy loop)."""
        for handler in self._subscription.event_handlers:
            handler.add_to_wait_set(wait_set)
        return wait_set.add_subscription(self._subscription.handle)

    def take_events(self, wait_set) -> None:
        """Runs the callback of each event handler the wait set found ready, as the executor
        would (the matched event's total count, rclpy's incompatible-QoS warnings)."""
        for handler in self._subscription.event_handlers:
            if handler.is_ready(wait_set):
                event = handler.take_data()
                if event is not None:
                    handler.callback(event)

    def poll_events(self) -> None:
        """Takes the events that are there now (a zero-timeout wait over them alone): the
        transport's wait runs them too, but it is skipped while messages keep coming."""
        handlers = self._subscription.event_handlers
        if self._event_wait_set is None:
            self._event_wait_set = _rclpy.WaitSet(0, 0, 0, 0, 0, len(handlers), self._context.handle)
        wait_set = self._event_wait_set
        wait_set.clear_entities()
        for handler in handlers:
            handler.add_to_wait_set(wait_set)
        wait_set.wait(0)
        self.take_events(wait_set)

    def drain(self) -> int:
        """Takes every message waiting in the rcl subscription into the queue, without blocking
        (the wait-set mode's receive, what the executor's callback does one call at a time)."""
        handle = self._subscription.handle
        msg_type = self._subscription.msg_type
        raw = not self._typed
        taken = 0
        while True:
            result = handle.take_message(msg_type, raw)
            if result is None:
                return taken
            self._queue.append(result[0])
            taken += 1

    def take(self) -> list:
        queue = self._queue
        if self._typed:
            samples = []
            while queue:
                samples.append(from_ros(queue.popleft(), self._message_class))
            return samples
        self.drain()
        samples = []
        while queue:
            message = self._decode(queue.popleft())
            if message is not None:
                samples.append(message)
        return samples

    def publisher_count(self) -> int:
        return self._subscription.get_publisher_count()

    def publishers_seen(self) -> int:
        # The matched event's total count, once it was taken; the current count before.
        if not self._typed:
            self.poll_events()
        return max(self._matched_total, self.publisher_count())

    def close(self) -> None:
        if self._event_wait_set is not None:
            self._event_wait_set.destroy_when_not_in_use()
            self._event_wait_set = None


_PROFILE_VARIABLES = ("FASTRTPS_DEFAULT_PROFILES_FILE", "FASTDDS_DEFAULT_PROFILES_FILE")
# What pin_rmw may set or remove; the transport puts them back as they were when it closes, so a
# later transport in the same process pins afresh (and does not take the removed profile for a
# user's).
_PINNED_VARIABLES = (
    "FASTRTPS_DEFAULT_PROFILES_FILE",
    "ROS_AUTOMATIC_DISCOVERY_RANGE",
    "ROS_STATIC_PEERS",
    "ROS_LOCALHOST_ONLY",
    "CYCLONEDDS_URI",
)


def pin_rmw(settings: DdsSettings) -> str | None:
    """Pins the RMW (Fast DDS) to the settings' interface and peers, before rclpy starts.

    A user's own Fast DDS profile (FASTRTPS_DEFAULT_PROFILES_FILE) wins, with a warning that the
    bridge's --interface/--peer then say nothing. ROS_AUTOMATIC_DISCOVERY_RANGE is set to SUBNET
    for this process: with LOCALHOST rmw_fastrtps replaces the profile's transports with its own,
    which bind to every interface; with the profile, SUBNET means "as the profile says".
    Returns the profile's path (None when the user's is used)."""
    if "cyclonedds" in os.environ.get("RMW_IMPLEMENTATION", ""):
        # rmw_cyclonedds_cpp on a ROS host: the same configuration as the cyclonedds backend's.
        if os.environ.get("CYCLONEDDS_URI"):
            log.warning("using CYCLONEDDS_URI as set: --interface and --peer are not applied")
        else:
            from .cyclone import cyclone_config

            os.environ["CYCLONEDDS_URI"] = cyclone_config(settings)
        return None
    users = next((os.environ[name] for name in _PROFILE_VARIABLES if os.environ.get(name)), None)
    if users:
        log.warning("using the Fast DDS profile %s: --interface and --peer are not applied", users)
        return None
    directory = tempfile.mkdtemp(prefix="sac_eo_fastdds-")
    path = os.path.join(directory, "profile.xml")
    with open(path, "w") as file:
        file.write(fastdds_profile(settings))
    os.environ["FASTRTPS_DEFAULT_PROFILES_FILE"] = path
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "SUBNET"
    os.environ.pop("ROS_STATIC_PEERS", None)
    os.environ.pop("ROS_LOCALHOST_ONLY", None)
    return path


class RclpyTransport(Transport):
    name = "rclpy"

    def __init__(self, settings: DdsSettings, node_name: str):
        self.settings = settings
        self.receive = os.environ.get("SAC_EO_RCLPY_RECEIVE", "waitset")
        if self.receive not in RECEIVE_MODES:
            raise ValueError(
                f"SAC_EO_RCLPY_RECEIVE must be one of {', '.join(RECEIVE_MODES)}, got {self.receive!r}"
            )
        self._typed = self.receive == "executor"
        self._environment = {name: os.environ.get(name) for name in _PINNED_VARIABLES}
        self._profile = pin_rmw(settings)
        self._context = rclpy.Context()
        # The bridge's CLI handles SIGINT/SIGTERM itself (a clean stop with its last actions);
        # rclpy's own handlers would shut the context down under it.
        rclpy.init(
            context=self._context,
            domain_id=settings.domain_id,
            signal_handler_options=rclpy.signals.SignalHandlerOptions.NO,
        )
        # The bridge has no ROS parameters; without their six services every wait is cheaper.
        self._node = rclpy.create_node(node_name, context=self._context, start_parameter_services=False)
        self._executor = None
        if self._typed:
            self._executor = SingleThreadedExecutor(context=self._context)
            self._executor.add_node(self._node)
        self._subscriptions: list[RclpySubscription] = []
        self._publishers: list[RclpyPublisher] = []
        self._wait_set = None

    @property
    def node(self):
        return self._node

    def publisher(self, topic: str, message_class: type, qos: QosKind) -> RclpyPublisher:
        publisher = RclpyPublisher(
            self._node.create_publisher(ros_class(message_class), topic, _WRITER_QOS[qos]), self._typed
        )
        self._publishers.append(publisher)
        return publisher

    def subscription(self, topic: str, message_class: type, qos: QosKind) -> RclpySubscription:
        subscription = RclpySubscription(self._node, topic, message_class, qos, self._typed)
        self._subscriptions.append(subscription)
        self._drop_wait_set()  # sized for the subscriptions and events there were
        return subscription

    def _drop_wait_set(self) -> None:
        if self._wait_set is not None:
            self._wait_set.destroy_when_not_in_use()
            self._wait_set = None

    def _pending(self) -> int:
        return sum(len(s._queue) for s in self._subscriptions)

    def wait(self, timeout_s: float) -> bool:
        if self.receive == "waitset":
            return self._wait_on_wait_set(timeout_s)
        if self._pending():
            timeout_s = 0.0
        self._executor.spin_once(timeout_sec=max(0.0, timeout_s))
        # Run what else is ready now; stop at the first spin that added nothing.
        for _ in range(_DRAIN_LIMIT):
            before = self._pending()
            self._executor.spin_once(timeout_sec=0.0)
            if self._pending() == before:
                break
        return self._pending() > 0

    def _wait_on_wait_set(self, timeout_s: float) -> bool:
        """What is there now, without an rcl wait (a take that finds nothing costs about 1 us, an
        rcl wait ~100 us); else one rcl wait set over the subscriptions and their events, then
        each ready subscription drained: what ``rclpy.wait_for_message`` does, without the
        executor's per-callback Python machinery."""
        for subscription in self._subscriptions:
            subscription.drain()
        if self._pending():
            return True
        if self._wait_set is None:
            events = sum(len(s._subscription.event_handlers) for s in self._subscriptions)
            self._wait_set = _rclpy.WaitSet(
                len(self._subscriptions), 0, 0, 0, 0, events, self._context.handle
            )
        wait_set = self._wait_set
        wait_set.clear_entities()
        indices = [subscription.add_to_wait_set(wait_set) for subscription in self._subscriptions]
        wait_set.wait(max(0, int(timeout_s * 1e9)))
        for subscription, index in zip(self._subscriptions, indices, strict=True):
            subscription.take_events(wait_set)
            if wait_set.is_ready("subscription", index):
                subscription.drain()
        return self._pending() > 0

    def flush(self, timeout_s: float) -> None:
        for publisher in self._publishers:
            publisher.wait_for_acks(timeout_s)

    def close(self) -> None:
        self._drop_wait_set()
        for subscription in self._subscriptions:
            subscription.close()
        if self._executor is not None:
            self._executor.shutdown()
        self._node.destroy_node()
        rclpy.shutdown(context=self._context)
        if self._profile is not None:
            shutil.rmtree(os.path.dirname(self._profile), ignore_errors=True)
        for name, value in self._environment.items():
            if value is None:
                os.environ.pop(name, None)
            else:
                os.environ[name] = value
