"""``ros2:`` config: ROS 2 namespace rules (rmw_validate_namespace), domain range, the Cyclone XML."""

from __future__ import annotations

from pathlib import Path

import pytest

from supervisor.config.ros2 import Ros2Config, namespace_error
from supervisor.errors import ConfigError
from supervisor.files.config_file import load_config
from supervisor.ros2.cyclone_config import cyclone_config_xml
from supervisor.ros2.topics import dds_topic, ros_topic


@pytest.mark.parametrize("namespace", ["/", "/robot1", "/fleet/robot_1", "/_private", "/A/b2/C_3"])
def test_valid_namespaces(namespace: str) -> None:
    assert namespace_error(namespace) is None


@pytest.mark.parametrize(
    ("namespace", "why"),
    [
        ("", "empty"),
        ("robot1", "must be absolute (start with '/'): write '/robot1'"),
        ("/robot1/", "must not end with '/'"),
        ("/fleet//robot1", "'//'"),
        ("/1robot", "starts with a digit"),
        ("/robot-1", "only letters, digits and '_'"),
        ("/robot 1", "only letters, digits and '_'"),
        ("/~robot", "only letters, digits and '_'"),
        ("/" + "a" * 245, "longer than 245"),
    ],
)
def test_invalid_namespaces_say_why(namespace: str, why: str) -> None:
    problem = namespace_error(namespace)
    assert problem is not None and why in problem


def _errors(tmp_path: Path, text: str) -> list[str]:
    path = tmp_path / "c.yaml"
    path.write_text(text, encoding="utf-8")
    with pytest.raises(ConfigError) as info:
        load_config(path)
    return info.value.errors


def test_the_validator_names_file_line_and_field(tmp_path: Path) -> None:
    errors = _errors(tmp_path, "ros2:\n  enabled: true\n  namespace: robot-1\n")
    assert len(errors) == 1
    assert "c.yaml:3: ros2.namespace: 'robot-1' is not a valid ROS 2 namespace: must be absolute" in errors[0]
    assert "token 'robot-1' may contain only letters, digits and '_'" in errors[0]


def test_domain_and_peers_are_checked(tmp_path: Path) -> None:
    errors = _errors(tmp_path, "ros2:\n  domain_id: 233\n  peers: ['10.0.0.1', 'bad peer!']\n")
    assert [e.split(": ")[1] for e in errors] == ["ros2.domain_id", "ros2.peers"]


def test_default_is_off() -> None:
    assert load_config(None).ros2 == Ros2Config()
    assert Ros2Config().enabled is False


def test_topic_names_follow_the_ros2_mapping() -> None:
    assert dds_topic("/robot1", "gesture_commands") == "rt/robot1/gesture_commands"
    assert dds_topic("/", "state") == "rt/state"
    assert ros_topic("/fleet/robot1", "estop") == "/fleet/robot1/estop"


def test_cyclone_config_restricts_interface_and_discovery() -> None:
    xml = cyclone_config_xml(Ros2Config(interface="lo", multicast=False, peers=("127.0.0.1",)))
    assert '<NetworkInterface name="lo"/>' in xml
    assert "<AllowMulticast>false</AllowMulticast>" in xml
    assert '<Peers><Peer address="127.0.0.1"/></Peers>' in xml
    default = cyclone_config_xml(Ros2Config())
    assert "<Interfaces>" not in default and "<Peers>" not in default
    assert "<AllowMulticast>true</AllowMulticast>" in default
