"""The sac_eo_msgs messages as cyclonedds IDL types with ROS 2 wire naming.

ROS 2 maps ``pkg/msg/Name`` to the DDS type ``pkg::msg::dds_::Name_`` and serializes it as a final
(plain) XCDR1 struct whose members follow the .msg order. The classes below mirror
``msgs/msg/*.msg`` field by field; ``tests/test_msgs.py`` parses the .msg files and fails if a
name, type or position differs, and checks the CDR bytes against rosbags' serializer.
"""

from dataclasses import dataclass, field

from cyclonedds.idl import IdlStruct
from cyclonedds.idl.types import float64, int32, sequence, uint32, uint64


@dataclass
class Time(IdlStruct, typename="builtin_interfaces::msg::dds_::Time_"):
    sec: int32 = 0
    nanosec: uint32 = 0


@dataclass
class Header(IdlStruct, typename="std_msgs::msg::dds_::Header_"):
    stamp: Time = field(default_factory=Time)
    frame_id: str = ""


@dataclass
class Action(IdlStruct, typename="sac_eo_msgs::msg::dds_::Action_"):
    header: Header = field(default_factory=Header)
    env_id: uint32 = 0
    episode: uint32 = 0
    step: uint32 = 0
    action: sequence[float64] = field(default_factory=list)


@dataclass
class EnvSpec(IdlStruct, typename="sac_eo_msgs::msg::dds_::EnvSpec_"):
    header: Header = field(default_factory=Header)
    bridge_id: str = ""
    task: str = ""
    first_env_id: uint32 = 0
    num_envs: uint32 = 0
    observation_size: uint32 = 0
    observation_names: sequence[str] = field(default_factory=list)
    action_size: uint32 = 0
    action_low: sequence[float64] = field(default_factory=list)
    action_high: sequence[float64] = field(default_factory=list)
    episode_length: uint32 = 0
    control_timestep: float64 = 0.0
    seed: uint32 = 0


@dataclass
class EpisodeReturn(IdlStruct, typename="sac_eo_msgs::msg::dds_::EpisodeReturn_"):
    header: Header = field(default_factory=Header)
    episode: uint32 = 0
    length: uint32 = 0
    episode_return: float64 = 0.0


@dataclass
class ExpertState(IdlStruct, typename="sac_eo_msgs::msg::dds_::ExpertState_"):
    header: Header = field(default_factory=Header)
    episode: uint32 = 0
    step: uint32 = 0
    state: sequence[float64] = field(default_factory=list)
    terminal: bool = False


@dataclass
class LearnerStatus(IdlStruct, typename="sac_eo_msgs::msg::dds_::LearnerStatus_"):
    header: Header = field(default_factory=Header)
    phase: str = ""
    env_steps: uint64 = 0
    updates: uint64 = 0
    episodes: uint32 = 0
    last_episode_return: float64 = 0.0
    last_eval_return: float64 = 0.0
    eps_k: float64 = 0.0
    delta_max: float64 = 0.0
    alpha: float64 = 0.0
    critic_loss: float64 = 0.0
    actor_loss: float64 = 0.0
    model_loss: float64 = 0.0
    j_pi_action_gradient: float64 = 0.0
    expert_action_gradient: float64 = 0.0
    updates_per_s: float64 = 0.0
    env_steps_per_s: float64 = 0.0
    expert_states: uint32 = 0
    dropped_wrong_size: uint64 = 0
    dropped_non_finite: uint64 = 0
    dropped_unknown_env: uint64 = 0
    dropped_out_of_order: uint64 = 0
    dropped_expert_states: uint64 = 0


@dataclass
class Observation(IdlStruct, typename="sac_eo_msgs::msg::dds_::Observation_"):
    header: Header = field(default_factory=Header)
    env_id: uint32 = 0
    episode: uint32 = 0
    observation: sequence[float64] = field(default_factory=list)


@dataclass
class Transition(IdlStruct, typename="sac_eo_msgs::msg::dds_::Transition_"):
    header: Header = field(default_factory=Header)
    env_id: uint32 = 0
    episode: uint32 = 0
    step: uint32 = 0
    observation: sequence[float64] = field(default_factory=list)
    action: sequence[float64] = field(default_factory=list)
    reward: float64 = 0.0
    next_observation: sequence[float64] = field(default_factory=list)
    terminal: bool = False
    truncated: bool = False
    fallback_action: bool = False


# ROS 2 type name ("pkg/msg/Name") of each message class, for the rclpy backend and for bags.
ROS_TYPE_NAMES: dict[type[IdlStruct], str] = {
    cls: cls.__idl_typename__.replace("::dds_::", "::").removesuffix("_").replace("::", "/")
    for cls in (Action, EnvSpec, EpisodeReturn, ExpertState, LearnerStatus, Observation, Transition)
}
ROS_TYPE_NAMES[Header] = "std_msgs/msg/Header"
ROS_TYPE_NAMES[Time] = "builtin_interfaces/msg/Time"


def stamp_from_ns(ns: int) -> Time:
    sec, nanosec = divmod(ns, 1_000_000_000)
    return Time(sec=sec, nanosec=nanosec)


def header_at(ns: int, frame_id: str = "") -> Header:
    return Header(stamp=stamp_from_ns(ns), frame_id=frame_id)


_ROS_PRIMITIVES = {
    bool: "bool",
    str: "string",
    int32: "int32",
    uint32: "uint32",
    uint64: "uint64",
    float64: "float64",
}
_ROS_FIELD_TYPES = {
    **_ROS_PRIMITIVES,
    **{sequence[t]: f"{name}[]" for t, name in _ROS_PRIMITIVES.items()},
}


def ros_field_type(annotation) -> str:
    """The .msg spelling of one member type ("float64[]", "std_msgs/Header")."""
    if isinstance(annotation, type) and issubclass(annotation, IdlStruct):
        return ROS_TYPE_NAMES[annotation].replace("/msg/", "/")
    for candidate, name in _ROS_FIELD_TYPES.items():
        if annotation == candidate:
            return name
    raise TypeError(f"no .msg spelling for member type {annotation!r}")


def msg_definition(cls: type[IdlStruct]) -> str:
    """The .msg text (without comments) that this class serializes, in member order."""
    return "".join(f"{ros_field_type(t)} {name}\n" for name, t in cls.__annotations__.items())


SAC_EO_MESSAGES = tuple(cls for cls in ROS_TYPE_NAMES if ROS_TYPE_NAMES[cls].startswith("sac_eo_msgs/"))


def rosbags_typestore():
    """A rosbags typestore (ROS 2 Jazzy) that also knows the sac_eo_msgs types."""
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    typestore = get_typestore(Stores.ROS2_JAZZY)
    types = {}
    for cls in SAC_EO_MESSAGES:
        types.update(get_types_from_msg(msg_definition(cls), ROS_TYPE_NAMES[cls]))
    typestore.register(types)
    return typestore


def to_dict(message) -> dict:
    """A message as plain JSON-able data: nested dicts, lists of floats, in member order."""
    values = {}
    for name in type(message).__annotations__:
        value = getattr(message, name)
        if isinstance(value, IdlStruct):
            value = to_dict(value)
        elif hasattr(value, "tolist"):
            value = value.tolist()
        elif isinstance(value, list):
            value = list(value)
        values[name] = value
    return values
