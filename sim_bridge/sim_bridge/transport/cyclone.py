"""cyclonedds backend: ROS 2 naming (topic ``rt/<name>``), XCDR1, pinned discovery."""

import logging
from xml.sax.saxutils import quoteattr

# The raw write/take of cyclonedds' C layer: the same calls DataWriter.write and DataReader.take
# make, minus cyclonedds' (slow) Python serializer, which sim_bridge.cdr replaces byte for byte.
from cyclonedds._clayer import ddspy_take, ddspy_write
from cyclonedds.core import (
    DDSException,
    InstanceState,
    Policy,
    Qos,
    ReadCondition,
    SampleState,
    ViewState,
    WaitSet,
)
from cyclonedds.domain import Domain, DomainParticipant
from cyclonedds.pub import DataWriter, Publisher
from cyclonedds.sub import DataReader, Subscriber
from cyclonedds.topic import Topic
from cyclonedds.util import duration

from .. import cdr
from . import LATCHED_READER_DEPTH, STREAM_DEPTH, DdsSettings, Transport
from . import Publisher as PublisherBase
from . import Qos as QosKind
from . import Subscription as SubscriptionBase

# ROS 2 uses XCDR1 for plain structs; RustDDS speaks nothing else.
_XCDR1 = Policy.DataRepresentation(use_cdrv0_representation=True)
_RELIABLE = Policy.Reliability.Reliable(max_blocking_time=duration(seconds=1))

_WRITER_QOS = {
    QosKind.LATCHED: Qos(_RELIABLE, Policy.Durability.TransientLocal, Policy.History.KeepLast(1), _XCDR1),
    QosKind.STREAM: Qos(_RELIABLE, Policy.Durability.Volatile, Policy.History.KeepLast(STREAM_DEPTH), _XCDR1),
}
_READER_QOS = {
    QosKind.LATCHED: Qos(
        _RELIABLE, Policy.Durability.TransientLocal, Policy.History.KeepLast(LATCHED_READER_DEPTH), _XCDR1
    ),
    QosKind.STREAM: Qos(_RELIABLE, Policy.Durability.Volatile, Policy.History.KeepAll, _XCDR1),
}


def cyclone_config(settings: DdsSettings) -> str:
    """Cyclone XML: one interface, no multicast unless asked, unicast peers, many participants."""
    peers = "".join(f"<Peer address={quoteattr(peer)}/>" for peer in settings.discovery_peers())
    return (
        "<CycloneDDS><Domain id='any'><General><Interfaces>"
        f"<NetworkInterface address={quoteattr(settings.interface)}/></Interfaces>"
        f"<AllowMulticast>{'true' if settings.multicast else 'false'}</AllowMulticast></General>"
        "<Discovery><ParticipantIndex>auto</ParticipantIndex>"
        f"<MaxAutoParticipantIndex>{settings.max_participants}</MaxAutoParticipantIndex>"
        f"<Peers>{peers}</Peers></Discovery></Domain></CycloneDDS>"
    )


def dds_topic_name(topic: str) -> str:
    if not topic.startswith("/"):
        raise ValueError(f"ROS topic names are absolute here, got {topic!r}")
    return "rt" + topic


log = logging.getLogger("sim_bridge.transport")


class CyclonePublisher(PublisherBase):
    def __init__(self, writer: DataWriter, topic: str):
        self._writer = writer
        self._topic = topic

    def publish(self, message) -> None:
        result = ddspy_write(self._writer._ref, cdr.encode_payload(message))
        if result < 0:
            raise DDSException(result, f"writing to {self._topic}")

    def subscriber_count(self) -> int:
        return self._writer.get_publication_matched_status().current_count

    def wait_for_acks(self, timeout_s: float) -> None:
        """Waits until every matched reader acknowledged, or the timeout passed (no error then).

        The C call itself: cyclonedds 11.0.1's DataWriter.wait_for_acks raises AttributeError on
        a timeout (it compares with a constant that does not exist), and a reader that left
        without a word (a killed learner, until its lease ends) never acknowledges.
        """
        result = self._writer._wait_for_acks(self._writer._ref, duration(seconds=timeout_s))
        if result not in (0, DDSException.DDS_RETCODE_TIMEOUT):
            raise DDSException(result, f"waiting for acknowledgments on {self._topic}")


class CycloneSubscription(SubscriptionBase):
    BATCH = 256
    _ANY_STATE = SampleState.Any | ViewState.Any | InstanceState.Any

    def __init__(self, reader: DataReader, topic: str, message_class: type):
        self._reader = reader
        self._topic = topic
        self._message_class = message_class
        self.malformed = 0

    def take(self) -> list:
        samples = []
        while True:
            batch = ddspy_take(self._reader._ref, self._ANY_STATE, self.BATCH)
            if isinstance(batch, int):
                raise DDSException(batch, f"taking from {self._topic}")
            for data, info in batch:
                # A writer leaving shows up as a sample without data (an InvalidSample).
                if info.valid_data:
                    message = self._decode(data)
                    if message is not None:
                        samples.append(message)
            if len(batch) < self.BATCH:
                return samples

    def publisher_count(self) -> int:
        return self._reader.get_subscription_matched_status().current_count

    def publishers_seen(self) -> int:
        return self._reader.get_subscription_matched_status().total_count


class CycloneTransport(Transport):
    name = "cyclonedds"

    def __init__(self, settings: DdsSettings):
        self.settings = settings
        self._domain = Domain(settings.domain_id, cyclone_config(settings))
        self._participant = DomainParticipant(settings.domain_id)
        self._publisher = Publisher(self._participant)
        self._subscriber = Subscriber(self._participant)
        self._waitset = WaitSet(self._participant)
        self._topics: dict[str, Topic] = {}
        self._publishers: list[CyclonePublisher] = []
        # Keeps the conditions alive as long as the waitset refers to them.
        self._conditions: list[ReadCondition] = []

    def _topic(self, topic: str, message_class: type) -> Topic:
        if topic not in self._topics:
            self._topics[topic] = Topic(self._participant, dds_topic_name(topic), message_class)
        return self._topics[topic]

    def publisher(self, topic: str, message_class: type, qos: QosKind) -> CyclonePublisher:
        writer = DataWriter(self._publisher, self._topic(topic, message_class), qos=_WRITER_QOS[qos])
        publisher = CyclonePublisher(writer, topic)
        self._publishers.append(publisher)
        return publisher

    def subscription(self, topic: str, message_class: type, qos: QosKind) -> CycloneSubscription:
        reader = DataReader(self._subscriber, self._topic(topic, message_class), qos=_READER_QOS[qos])
        condition = ReadCondition(reader, SampleState.NotRead | ViewState.Any | InstanceState.Any)
        self._waitset.attach(condition)
        self._conditions.append(condition)
        return CycloneSubscription(reader, topic, message_class)

    def wait(self, timeout_s: float) -> bool:
        return self._waitset.wait(max(0, int(timeout_s * 1e9))) > 0

    def flush(self, timeout_s: float) -> None:
        for publisher in self._publishers:
            publisher.wait_for_acks(timeout_s)

    def close(self) -> None:
        for condition in self._conditions:
            self._waitset.detach(condition)
        self._conditions.clear()
        self._participant = None
        self._domain = None
