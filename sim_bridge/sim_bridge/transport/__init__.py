"""One small publish/subscribe interface over two DDS stacks.

``cyclonedds`` (PyPI) speaks the ROS 2 wire protocol directly and is the default where ROS is not
installed; ``rclpy`` is used on a ROS 2 host. The bridge only needs: publishers, subscriptions that
are polled with ``take``, a blocking ``wait`` for new data, and the number of matched peers (to
notice a learner joining or leaving).
"""

import enum
import logging
import os
from abc import ABC, abstractmethod
from dataclasses import dataclass, field

from .. import cdr

log = logging.getLogger("sim_bridge.transport")


class Qos(enum.Enum):
    # reliable, transient local, writers keep last 1: late joiners still read the last sample.
    # Readers keep LATCHED_READER_DEPTH: every writer's sample counts (one EnvSpec per bridge).
    LATCHED = "latched"
    # reliable, volatile, deep history: nothing may be lost in the step protocol.
    STREAM = "stream"


# Writer history depth of STREAM topics; readers keep everything (KeepAll).
STREAM_DEPTH = 4096
# Reader history depth of LATCHED topics. The messages have no key, so keep-last-1 in a reader
# would keep one sample of all writers together: two bridges' EnvSpecs arriving between two takes
# would lose one. This many publishers of one latched topic may share a domain.
LATCHED_READER_DEPTH = 64


class Publisher(ABC):
    @abstractmethod
    def publish(self, message) -> None: ...

    @abstractmethod
    def subscriber_count(self) -> int: ...


class Subscription(ABC):
    """Set by a backend's constructor: ``_topic``, ``_message_class`` and ``malformed`` (0)."""

    _topic: str
    _message_class: type
    malformed: int

    def _decode(self, data: bytes):
        """The sample in ``data`` (CDR), or None for a malformed one: counted and logged."""
        try:
            return cdr.decode_sample(self._message_class, data)
        except Exception as error:
            self.malformed += 1
            log.warning("dropped a malformed sample on %s: %s", self._topic, error)
            return None

    @abstractmethod
    def take(self) -> list:
        """All samples received since the last call, oldest first."""

    @abstractmethod
    def publisher_count(self) -> int: ...

    def publishers_seen(self) -> int:
        """Writers matched so far, including gone ones; backends without it report the current count."""
        return self.publisher_count()


class Transport(ABC):
    name: str

    @abstractmethod
    def publisher(self, topic: str, message_class: type, qos: Qos) -> Publisher: ...

    @abstractmethod
    def subscription(self, topic: str, message_class: type, qos: Qos) -> Subscription: ...

    @abstractmethod
    def wait(self, timeout_s: float) -> bool:
        """Blocks until some subscription has data (True) or the timeout passed (False)."""

    def flush(self, timeout_s: float) -> None:  # noqa: B027 - optional for backends
        """Waits (bounded) until reliable readers acknowledged what was published."""

    @abstractmethod
    def close(self) -> None: ...

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False


def default_domain_id() -> int:
    return int(os.environ.get("ROS_DOMAIN_ID", "0"))


@dataclass(frozen=True)
class DdsSettings:
    """Where DDS traffic goes. The defaults keep it on this host (see the README)."""

    domain_id: int = field(default_factory=default_domain_id)
    interface: str = "127.0.0.1"
    # Unicast discovery peers; None means [interface] when the interface is loopback, else none.
    peers: tuple[str, ...] | None = None
    multicast: bool = False
    max_participants: int = 64

    def discovery_peers(self) -> tuple[str, ...]:
        if self.peers is not None:
            return self.peers
        return (self.interface,) if self.interface.startswith("127.") else ()


BACKENDS = ("auto", "cyclonedds", "rclpy")


def rclpy_available() -> bool:
    try:
        import rclpy  # noqa: F401
        from sac_eo_msgs import msg  # noqa: F401
    except ImportError:
        return False
    return True


def open_transport(backend: str, settings: DdsSettings, node_name: str = "sac_eo_sim_bridge") -> Transport:
    """``auto`` picks rclpy when it and the generated sac_eo_msgs are importable, else cyclonedds."""
    if backend not in BACKENDS:
        raise ValueError(f"unknown transport backend {backend!r}; choose one of {', '.join(BACKENDS)}")
    if backend == "rclpy" or (backend == "auto" and rclpy_available()):
        from .ros import RclpyTransport

        return RclpyTransport(settings, node_name)
    from .cyclone import CycloneTransport

    return CycloneTransport(settings)
