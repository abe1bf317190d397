"""``ros2:`` section: the optional ROS 2 interface over DDS (``supervisor.ros2``, extra ``[ros2]``).

Off by default. When on, the daemon publishes what it sees and decides on ROS 2 topics under
``namespace`` and takes one input from the network, ``<namespace>/estop``. Nothing here changes
how the robot is driven: the daemon never needs ROS to drive the base.
"""

from __future__ import annotations

import ipaddress
import re

from pydantic import Field, field_validator

from supervisor.config.base import StrictModel

# rmw_validate_namespace: RMW_TOPIC_MAX_NAME_LENGTH (255 - 8) less the shortest topic ("/x")
NAMESPACE_MAX_LENGTH = 245
# the domain id becomes a UDP port (7400 + 250 * id + ...): 232 is the largest that fits
DOMAIN_ID_MAX = 232
_TOKEN = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")
_INTERFACE = re.compile(r"[A-Za-z0-9_.:@-]{1,15}")


def namespace_error(namespace: str) -> str | None:
    """Why ``namespace`` is not a valid absolute ROS 2 namespace, or None (rmw's rules)."""
    if not namespace:
        return "empty; the root namespace is '/'"
    if not namespace.startswith("/"):
        rest = namespace_error("/" + namespace)
        return "must be absolute (start with '/')" + (f"; and {rest}" if rest else f": write '/{namespace}'")
    if len(namespace) > NAMESPACE_MAX_LENGTH:
        return f"longer than {NAMESPACE_MAX_LENGTH} characters"
    if namespace == "/":
        return None
    if namespace.endswith("/"):
        return "must not end with '/'"
    if "//" in namespace:
        return "must not contain '//'"
    for token in namespace[1:].split("/"):
        if not _TOKEN.fullmatch(token):
            if token[:1].isdigit():
                return f"token {token!r} starts with a digit"
            return f"token {token!r} may contain only letters, digits and '_'"
    return None


class Ros2Config(StrictModel):
    """``ros2``: publisher and e-stop subscription on DDS (Cyclone DDS), ROS 2 naming and QoS."""

    enabled: bool = Field(
        default=False,
        description="Publish on ROS 2 topics and accept a remote e-stop; needs the [ros2] extra. "
        "false: nothing DDS is loaded.",
    )
    domain_id: int = Field(
        default=0, ge=0, le=DOMAIN_ID_MAX,
        description="DDS domain (ROS_DOMAIN_ID of the ROS 2 machines that should see this robot).",
    )  # fmt: skip
    namespace: str = Field(
        default="/",
        description="ROS 2 namespace of this robot's topics, e.g. /robot1 (topics /robot1/state ...).",
    )
    interface: str | None = Field(
        default=None,
        description="Network interface DDS may use (e.g. eth0, lo); null: Cyclone DDS's own choice.",
    )
    multicast: bool = Field(
        default=True,
        description="Use multicast for discovery; false: unicast discovery to `peers` only.",
    )
    peers: tuple[str, ...] = Field(
        default=(), max_length=64,
        description="Addresses (IPv4/IPv6 or host names) to send discovery to; needed when multicast "
        "is off or not routed between the machines.",
    )  # fmt: skip

    @field_validator("namespace")
    @classmethod
    def _valid_namespace(cls, value: str) -> str:
        problem = namespace_error(value)
        if problem is not None:
            raise ValueError(f"{value!r} is not a valid ROS 2 namespace: {problem}")
        return value

    @field_validator("interface")
    @classmethod
    def _interface_name(cls, value: str | None) -> str | None:
        if value is not None and not _INTERFACE.fullmatch(value):
            raise ValueError(f"{value!r} is not a network interface name (like eth0 or lo)")
        return value

    @field_validator("peers")
    @classmethod
    def _peer_addresses(cls, value: tuple[str, ...]) -> tuple[str, ...]:
        for peer in value:
            try:
                ipaddress.ip_address(peer)
            except ValueError:
                if not re.fullmatch(r"[A-Za-z0-9]([A-Za-z0-9.-]{0,252})", peer):
                    raise ValueError(f"peer {peer!r} is neither an IP address nor a host name") from None
        return value
