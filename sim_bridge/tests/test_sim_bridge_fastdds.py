"""The Fast DDS profile of the rclpy transport (tested without rclpy; the ROS tests run it)."""

import xml.etree.ElementTree as ET
from pathlib import Path

from sim_bridge.transport import DdsSettings
from sim_bridge.transport.fastdds import fastdds_profile

SHIPPED = Path(__file__).resolve().parents[1] / "fastdds-loopback.xml"
NS = {"f": "http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles"}


def canonical(text: str) -> str:
    root = ET.fromstring(text.encode())
    for element in root.iter():
        element.text = (element.text or "").strip() or None
        element.tail = None
    return ET.tostring(root, encoding="unicode")


def test_shipped_loopback_profile_is_the_transports_default():
    assert canonical(SHIPPED.read_text()) == canonical(fastdds_profile(DdsSettings(domain_id=0)))


def test_profile_pins_interface_peers_and_multicast():
    root = ET.fromstring(fastdds_profile(DdsSettings(interface="192.168.1.11", peers=("192.168.1.10",))))
    whitelist = root.findall(".//f:interfaceWhiteList/f:address", NS)
    assert [a.text for a in whitelist] == ["192.168.1.11"]
    peers = root.findall(".//f:initialPeersList/f:locator/f:udpv4/f:address", NS)
    assert [a.text for a in peers] == ["192.168.1.10"]
    assert root.find(".//f:useBuiltinTransports", NS).text == "false"
    assert root.find(".//f:metatrafficUnicastLocatorList", NS) is not None
    # --multicast: the default multicast discovery locators come back.
    multicast = ET.fromstring(fastdds_profile(DdsSettings(multicast=True)))
    assert multicast.find(".//f:metatrafficUnicastLocatorList", NS) is None
