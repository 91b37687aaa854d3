"""The cyclonedds types match msgs/msg/*.msg field by field and byte for byte."""

import math

import numpy as np
import pytest
from bridge_testing import MSG_DIR
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from sim_bridge import cdr, msgs

MSG_FILES = sorted(MSG_DIR.glob("*.msg"))


def fields_of_msg_file(text: str) -> list[str]:
    lines = (line.split("#", 1)[0].strip() for line in text.splitlines())
    return [" ".join(line.split()) for line in lines if line]


def test_every_msg_file_has_a_class_and_back():
    file_names = {f"sac_eo_msgs/msg/{path.stem}" for path in MSG_FILES}
    class_names = {msgs.ROS_TYPE_NAMES[cls] for cls in msgs.SAC_EO_MESSAGES}
    assert file_names and file_names == class_names


@pytest.mark.parametrize("cls", msgs.SAC_EO_MESSAGES, ids=lambda c: c.__name__)
def test_class_fields_equal_msg_file(cls):
    path = MSG_DIR / f"{cls.__name__}.msg"
    assert msgs.msg_definition(cls).splitlines() == fields_of_msg_file(path.read_text())


@pytest.mark.parametrize("cls", msgs.SAC_EO_MESSAGES, ids=lambda c: c.__name__)
def test_dds_type_name_follows_ros2_naming(cls):
    assert cls.__idl_typename__ == f"sac_eo_msgs::msg::dds_::{cls.__name__}_"


def test_nested_type_names():
    assert msgs.Header.__idl_typename__ == "std_msgs::msg::dds_::Header_"
    assert msgs.Time.__idl_typename__ == "builtin_interfaces::msg::dds_::Time_"


@pytest.fixture(scope="module")
def file_typestore():
    """rosbags' types built from the .msg files themselves, independent of sim_bridge.msgs."""
    typestore = get_typestore(Stores.ROS2_JAZZY)
    types = {}
    for path in MSG_FILES:
        types.update(get_types_from_msg(path.read_text(), f"sac_eo_msgs/msg/{path.stem}"))
    typestore.register(types)
    return typestore


def sample_value(ros_type: str, index: int):
    """A distinct, alignment-exercising value for a member of the given .msg type."""
    base = ros_type.removesuffix("[]")
    if ros_type.endswith("[]"):
        return [sample_value(base, index * 7 + k) for k in range(index % 4)]
    if base == "bool":
        return index % 2 == 1
    if base == "string":
        return "é" * (index % 3) + "x" * index
    if base in ("uint32", "uint64"):
        return 2 ** (31 if base == "uint32" else 63) + index
    if base == "int32":
        return -(2**31) + index
    if base == "float64":
        return (-1.0) ** index * math.pi * 10.0 ** (index - 5)
    raise AssertionError(f"no sample for {ros_type}")


def sample_message(cls, seed: int):
    values = {}
    for index, (name, annotation) in enumerate(cls.__annotations__.items()):
        if name == "header":
            stamp = msgs.Time(sec=-5 + seed, nanosec=999_999_999)
            values[name] = msgs.Header(stamp=stamp, frame_id="f" * seed)
        else:
            values[name] = sample_value(msgs.ros_field_type(annotation), index + seed)
    return cls(**values)


def to_rosbags(typestore, message):
    ros_cls = typestore.types[msgs.ROS_TYPE_NAMES[type(message)]]
    kwargs = {}
    for name in type(message).__annotations__:
        value = getattr(message, name)
        if isinstance(value, (msgs.Header, msgs.Time)):
            value = to_rosbags(typestore, value)
        elif isinstance(value, list) and (not value or isinstance(value[0], float)):
            value = np.array(value, dtype=np.float64)
        kwargs[name] = value
    return ros_cls(**kwargs)


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
@pytest.mark.parametrize("cls", msgs.SAC_EO_MESSAGES, ids=lambda c: c.__name__)
def test_cdr_bytes_equal_rosbags(file_typestore, cls, seed):
    message = sample_message(cls, seed)
    ours = message.serialize()
    ros_message = to_rosbags(file_typestore, message)
    theirs = bytes(file_typestore.serialize_cdr(ros_message, msgs.ROS_TYPE_NAMES[cls]))
    assert ours[:4] == b"\x00\x01\x00\x00", "XCDR1 little endian header"
    # cyclonedds pads the payload to a multiple of 4 only when writing to the wire.
    assert ours == theirs
    assert cls.deserialize(theirs) == message


def test_generated_typestore_matches_file_typestore(file_typestore):
    generated = msgs.rosbags_typestore()
    for cls in msgs.SAC_EO_MESSAGES:
        name = msgs.ROS_TYPE_NAMES[cls]
        assert generated.fielddefs[name] == file_typestore.fielddefs[name]


@pytest.mark.parametrize("seed", [0, 3])
@pytest.mark.parametrize("cls", msgs.SAC_EO_MESSAGES, ids=lambda c: c.__name__)
def test_fast_codec_equals_cyclonedds_and_round_trips(cls, seed):
    message = sample_message(cls, seed)
    encoded = cdr.encode(message)
    assert encoded == message.serialize()
    assert cdr.decode(cls, encoded) == message


def test_fast_codec_takes_numpy_arrays():
    as_list = msgs.Action(env_id=1, action=[0.5, -1.25, 3.0])
    as_array = msgs.Action(env_id=1, action=np.array([0.5, -1.25, 3.0]))
    assert cdr.encode(as_array) == cdr.encode(as_list) == as_list.serialize()


def test_malformed_bytes_raise_a_decode_error():
    good = cdr.encode(msgs.Transition(env_id=2, observation=[1.0, 2.0], action=[0.5], next_observation=[3.0]))
    for cut in (3, 10, 30, len(good) - 10):
        with pytest.raises(cdr.DecodeError, match="Transition"):
            cdr.decode(msgs.Transition, good[:cut])
    with pytest.raises(cdr.DecodeError, match="encapsulation 00000000"):
        cdr.decode(msgs.Transition, b"\0\0\0\0" + good[4:])
