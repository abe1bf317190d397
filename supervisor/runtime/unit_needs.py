"""What the shipped systemd unit must allow for a config: the ROS 2 network (issue 24, #6).

The unit (``config/gesture-supervisor.service``) denies every IP address but localhost
(``IPAddressDeny=any``, ``IPAddressAllow=localhost``): the metrics endpoint is loopback-only and
nothing else of the daemon talks IP. With ``ros2.enabled`` on a real network interface that
blocks DDS silently: the fleet e-stop from a workstation never arrives, and nothing says so.
Here the config says what the unit needs: the interface's IPv4 network (discovery and data from
the other hosts), Cyclone's discovery multicast group when multicast is on, and the unicast
peers. ``check-config`` prints it and ``check-config --unit-drop-in`` writes the drop-in.
"""

from __future__ import annotations

import fcntl
import ipaddress
import socket
import struct
from dataclasses import dataclass

from supervisor.config.ros2 import Ros2Config

DROP_IN_PATH = "/etc/systemd/system/gesture-supervisor.service.d/ros2.conf"
# Cyclone DDS's default SPDP multicast address (its <Discovery><SPDPMulticastAddress>)
DISCOVERY_MULTICAST = "239.255.0.1"
_SIOCGIFADDR, _SIOCGIFNETMASK = 0x8915, 0x891B


@dataclass(frozen=True, slots=True)
class UnitNeeds:
    """The ``IPAddressAllow=`` entries a ros2 config needs beyond the unit's ``localhost``."""

    interface: str | None
    allow: tuple[str, ...]
    problem: str | None = None  # why the list may be incomplete (interface unknown here, host names)

    def summary(self) -> str:
        where = f"ros2 on {self.interface}" if self.interface else "ros2 on Cyclone's own choice of interface"
        text = (f"systemd unit: {where} needs IPAddressAllow={' '.join(self.allow)} (the shipped unit "
                f"allows only localhost); write the drop-in with check-config FILE --unit-drop-in > "
                f"{DROP_IN_PATH}, then systemctl daemon-reload")  # fmt: skip
        return text + (f"; {self.problem}" if self.problem else "")


def interface_network(name: str) -> str | None:
    """The IPv4 network of interface ``name`` (e.g. ``10.0.2.0/24``), or None when it has none here."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as probe:
        request = struct.pack("256s", name.encode()[:15])
        try:
            address = socket.inet_ntoa(fcntl.ioctl(probe.fileno(), _SIOCGIFADDR, request)[20:24])
            mask = socket.inet_ntoa(fcntl.ioctl(probe.fileno(), _SIOCGIFNETMASK, request)[20:24])
        except OSError:  # no such interface, or no IPv4 address on it
            return None
    return str(ipaddress.ip_network(f"{address}/{mask}", strict=False))


def unit_needs(cfg: Ros2Config) -> UnitNeeds | None:
    """What the unit must allow for ``cfg``; None when the shipped unit already does (ros2 off, or
    loopback only)."""
    if not cfg.enabled or cfg.interface == "lo":
        return None
    allow: list[str] = []
    problems: list[str] = []
    if cfg.interface is None:
        problems.append("ros2.interface is null: name the interface (e.g. eth0) so that only its "
                        "network is allowed; until then this allows any address")  # fmt: skip
        allow.append("any")
    else:
        network = interface_network(cfg.interface)
        if network is None:
            problems.append(f"interface {cfg.interface} has no IPv4 address on this machine: run "
                            "check-config on the robot")  # fmt: skip
        else:
            allow.append(network)
    if cfg.multicast:
        allow.append(DISCOVERY_MULTICAST)
    names = []
    for peer in cfg.peers:
        try:
            allow.append(str(ipaddress.ip_address(peer)))
        except ValueError:
            names.append(peer)
    if names:
        problems.append(f"peers {', '.join(names)} are host names: add their addresses")
    return UnitNeeds(cfg.interface, tuple(dict.fromkeys(allow)), "; ".join(problems) or None)


def drop_in(needs: UnitNeeds) -> str:
    """The drop-in file that lets the unit carry the ROS 2 traffic ``needs`` describes."""
    lines = [
        f"# {DROP_IN_PATH}: written by gesture-supervisor check-config --unit-drop-in",
        f"# ros2 on {needs.interface or 'any interface'}: DDS discovery and data with the fleet's hosts",
    ]
    if needs.problem:
        lines.append(f"# note: {needs.problem}")
    lines += ["[Service]", f"IPAddressAllow={' '.join(needs.allow)}" if needs.allow else "# nothing to allow"]
    return "\n".join(lines) + "\n"
