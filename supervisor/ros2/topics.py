"""The supervisor's ROS 2 interface as data: topics, DDS names, QoS (pure, no DDS import).

ROS 2 maps a topic ``/robot1/state`` to the DDS topic ``rt/robot1/state`` and a message type
``std_msgs/msg/String`` to the DDS type ``std_msgs::msg::dds_::String_`` (design article "Topic
and Service name mapping to DDS"; rosidl's DDS type names). With those names any ROS 2 node,
``ros2 topic echo`` and rosbag see the topics without a ROS install on the robot.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import IntEnum, StrEnum

STRING_TYPE = "std_msgs::msg::dds_::String_"
BOOL_TYPE = "std_msgs::msg::dds_::Bool_"
TIME_TYPE = "builtin_interfaces::msg::dds_::Time_"
HEADER_TYPE = "std_msgs::msg::dds_::Header_"
KEY_VALUE_TYPE = "diagnostic_msgs::msg::dds_::KeyValue_"
DIAGNOSTIC_STATUS_TYPE = "diagnostic_msgs::msg::dds_::DiagnosticStatus_"
DIAGNOSTIC_ARRAY_TYPE = "diagnostic_msgs::msg::dds_::DiagnosticArray_"


class Durability(StrEnum):
    VOLATILE = "volatile"
    TRANSIENT_LOCAL = "transient_local"


@dataclass(frozen=True, slots=True)
class TopicQos:
    """The QoS of one topic: always reliable, keep-last ``depth``."""

    durability: Durability = Durability.VOLATILE
    depth: int = 10


# ROS 2's default profile (rmw_qos_profile_default): reliable, volatile, keep last 10
ROS2_DEFAULT_QOS = TopicQos()
# "latched" in ROS 2 terms: a late subscriber asking for transient local gets the last sample
LATCHED_QOS = TopicQos(Durability.TRANSIENT_LOCAL, depth=1)


@dataclass(frozen=True, slots=True)
class TopicSpec:
    """One topic of the interface: its ROS 2 name below the namespace, type and QoS."""

    name: str
    ros_type: str  # as ROS 2 tools spell it (the DDS type name is the message struct's typename)
    qos: TopicQos
    what: str


GESTURE_COMMANDS = TopicSpec(
    "gesture_commands", "std_msgs/msg/String", ROS2_DEFAULT_QOS,
    "one message per executed command: 'navigate NE', 'home', 'stop', 'estop', 'reset'",
)  # fmt: skip
STATE = TopicSpec(
    "state", "std_msgs/msg/String", LATCHED_QOS,
    "JSON: state, latched causes, speed scale, current command; on every change",
)  # fmt: skip
PERSONS = TopicSpec(
    "persons", "std_msgs/msg/String", ROS2_DEFAULT_QOS,
    "JSON: distance, uncertainty and zone per tracked person; at most 10 Hz, on new evidence",
)  # fmt: skip
DIAGNOSTICS = TopicSpec(
    "diagnostics", "diagnostic_msgs/msg/DiagnosticArray", ROS2_DEFAULT_QOS,
    "drives, bus, camera, models, journal, loop timing, DDS; 1 Hz",
)  # fmt: skip
ESTOP = TopicSpec(
    "estop", "std_msgs/msg/Bool", ROS2_DEFAULT_QOS,
    "subscribed: true latches an e-stop with cause remote_estop (false does nothing)",
)  # fmt: skip
PUBLISHED = (GESTURE_COMMANDS, STATE, PERSONS, DIAGNOSTICS)


def ros_topic(namespace: str, name: str) -> str:
    """The fully qualified ROS 2 topic name, e.g. ``/robot1/state`` (root namespace: ``/state``)."""
    return ("" if namespace == "/" else namespace) + "/" + name


def dds_topic(namespace: str, name: str) -> str:
    """The DDS topic a ROS 2 topic maps to: ``rt`` + the fully qualified name."""
    return "rt" + ros_topic(namespace, name)


class DiagnosticLevel(IntEnum):
    """diagnostic_msgs/DiagnosticStatus levels."""

    OK = 0
    WARN = 1
    ERROR = 2
    STALE = 3


@dataclass(frozen=True, slots=True)
class Diagnostic:
    """One diagnostic_msgs/DiagnosticStatus as plain values."""

    level: DiagnosticLevel
    name: str
    message: str
    hardware_id: str = ""
    values: tuple[tuple[str, str], ...] = ()
