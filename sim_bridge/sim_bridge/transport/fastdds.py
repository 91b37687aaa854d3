"""Fast DDS settings of the rclpy backend, without importing rclpy (so they are testable anywhere).

``fastdds_profile`` is the XML profile the rclpy transport hands Fast DDS (through
FASTRTPS_DEFAULT_PROFILES_FILE); ``sim_bridge/fastdds-loopback.xml`` is the same profile for the
default settings, for other rclpy programs on this host (tests/ros2_peer.py, a user's own nodes).
"""

from xml.sax.saxutils import quoteattr

from . import DdsSettings


def fastdds_profile(settings: DdsSettings) -> str:
    """A Fast DDS XML profile (the default participant profile) that pins a participant the way
    cyclone_config pins the cyclonedds backend: UDP on the one interface only (every socket
    bound to that address), unicast discovery to the peers (participant ids 0-31 of each), no
    multicast unless asked; shared memory stays on for Fast DDS peers on this host."""
    interface = quoteattr(settings.interface)[1:-1]
    peers = "".join(
        f"<locator><udpv4><address>{quoteattr(peer)[1:-1]}</address></udpv4></locator>"
        for peer in settings.discovery_peers()
    )
    unicast = f"<locator><udpv4><address>{interface}</address></udpv4></locator>"
    metatraffic = (
        ""
        if settings.multicast
        else f"<metatrafficUnicastLocatorList>{unicast}</metatrafficUnicastLocatorList>"
    )
    return (
        '<?xml version="1.0" encoding="UTF-8"?>'
        '<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles"><profiles>'
        "<transport_descriptors>"
        "<transport_descriptor><transport_id>sac_eo_udp</transport_id><type>UDPv4</type>"
        f"<interfaceWhiteList><address>{interface}</address></interfaceWhiteList>"
        f"<maxInitialPeersRange>{FASTDDS_PEER_PARTICIPANTS}</maxInitialPeersRange></transport_descriptor>"
        "<transport_descriptor><transport_id>sac_eo_shm</transport_id><type>SHM</type></transport_descriptor>"
        "</transport_descriptors>"
        '<participant profile_name="sac_eo_pinned" is_default_profile="true"><rtps>'
        f"<builtin>{metatraffic}<initialPeersList>{peers}</initialPeersList></builtin>"
        f"<defaultUnicastLocatorList>{unicast}</defaultUnicastLocatorList>"
        "<userTransports><transport_id>sac_eo_udp</transport_id><transport_id>sac_eo_shm</transport_id></userTransports>"
        "<useBuiltinTransports>false</useBuiltinTransports>"
        "</rtps></participant></profiles></dds>"
    )


# Unicast discovery reaches the well-known ports of this many participant ids on each peer.
FASTDDS_PEER_PARTICIPANTS = 32
