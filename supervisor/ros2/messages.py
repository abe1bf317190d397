"""The ROS 2 message types the supervisor uses, as rosidl generates them for DDS.

Type names ``<package>::msg::dds_::<Name>_`` and the field order of the ``.msg`` files
(std_msgs/String, std_msgs/Bool, builtin_interfaces/Time, std_msgs/Header, diagnostic_msgs/
KeyValue, DiagnosticStatus, DiagnosticArray): plain CDR, final structs, so a stock ROS 2 node
(rmw_fastrtps or rmw_cyclonedds) reads them. ``byte`` is ``octet`` (uint8) in the IDL.

No ``from __future__ import annotations`` here: cyclonedds reads these annotations at run time
and resolves ``sequence[KeyValue]`` only as a real type, not as a string.
"""


from dataclasses import dataclass, field
from typing import TYPE_CHECKING

from cyclonedds.idl import IdlStruct
from cyclonedds.idl.types import int32, uint8, uint32

if TYPE_CHECKING:  # sequence[T] holds a list of T; cyclonedds' own class is not generic for mypy
    sequence = list
else:
    from cyclonedds.idl.types import sequence

from supervisor.ros2.topics import (
    BOOL_TYPE,
    DIAGNOSTIC_ARRAY_TYPE,
    DIAGNOSTIC_STATUS_TYPE,
    HEADER_TYPE,
    KEY_VALUE_TYPE,
    STRING_TYPE,
    TIME_TYPE,
)


@dataclass
class String(IdlStruct, typename=STRING_TYPE):
    data: str = ""


@dataclass
class Bool(IdlStruct, typename=BOOL_TYPE):
    data: bool = False


@dataclass
class Time(IdlStruct, typename=TIME_TYPE):
    sec: int32 = 0
    nanosec: uint32 = 0


@dataclass
class Header(IdlStruct, typename=HEADER_TYPE):
    stamp: Time = field(default_factory=Time)
    frame_id: str = ""


@dataclass
class KeyValue(IdlStruct, typename=KEY_VALUE_TYPE):
    key: str = ""
    value: str = ""


@dataclass
class DiagnosticStatus(IdlStruct, typename=DIAGNOSTIC_STATUS_TYPE):
    level: uint8 = 0
    name: str = ""
    message: str = ""
    hardware_id: str = ""
    values: sequence[KeyValue] = field(default_factory=list)


@dataclass
class DiagnosticArray(IdlStruct, typename=DIAGNOSTIC_ARRAY_TYPE):
    header: Header = field(default_factory=Header)
    status: sequence[DiagnosticStatus] = field(default_factory=list)
