"""Transport.rejoin over real cyclonedds (domain id 37): the handles the bridge holds keep working on
the new participant, whose endpoints are new (so a peer that dropped the old one discovers them).
The whole pause-and-continue story with the Rust learner is tests/test_e2e_stall.py.
"""

from sim_bridge import msgs
from sim_bridge.transport import DdsSettings, Qos
from sim_bridge.transport.cyclone import CycloneTransport

DOMAIN_ID = 37


def observation(episode: int) -> msgs.Observation:
    return msgs.Observation(header=msgs.header_at(0), env_id=3, episode=episode, observation=[0.5, -1.0])


def received(transport: CycloneTransport, subscription, timeout_s: float = 5.0) -> list:
    transport.wait(timeout_s)
    return subscription.take()


def test_publishers_and_subscriptions_survive_a_rejoin():
    with CycloneTransport(DdsSettings(domain_id=DOMAIN_ID)) as transport:
        publisher = transport.publisher("/rejoin_test/observation", msgs.Observation, Qos.STREAM)
        subscription = transport.subscription("/rejoin_test/observation", msgs.Observation, Qos.STREAM)
        old_writer = publisher._writer
        old_guid = transport._participant.guid
        publisher.publish(observation(0))
        assert [m.episode for m in received(transport, subscription)] == [0]

        assert transport.rejoin()
        assert transport._participant.guid != old_guid
        assert publisher._writer is not old_writer
        publisher.publish(observation(1))
        assert [m.episode for m in received(transport, subscription)] == [1]
        assert publisher.subscriber_count() == 1 and subscription.publisher_count() == 1
        transport.flush(timeout_s=2.0)
        assert not publisher.unacknowledged()
