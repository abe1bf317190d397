"""Bad configuration files: each gives clear messages naming file, line and YAML path."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from supervisor.errors import ConfigError
from supervisor.files.config_file import default_config_path, load_config
from supervisor.files.yaml_reader import load_yaml_with_lines
from supervisor.vocabulary import GestureAction


def errors_of(tmp_path: Path, text: str, name: str = "c.yaml") -> list[str]:
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    with pytest.raises(ConfigError) as info:
        load_config(path)
    return [e.replace(str(path), name) for e in info.value.errors]


CASES = [
    pytest.param(
        "gestures:\n  fist:\n    action: hom\n",
        "c.yaml:3: gestures.fist.action: unknown action 'hom' "
        "(expected one of: estop, stop, home, navigate, reset, none)",
        id="unknown-action",
    ),
    pytest.param(
        "gestures:\n  wave: {action: none}\n",
        "c.yaml:2: gestures.wave: unknown key 'wave' (expected one of: open_palm, fist, pointing, "
        "thumbs_up, peace)",
        id="unknown-gesture",
    ),
    pytest.param("camera: {}\n", "c.yaml:1: camera: unknown key 'camera' (expected one of: gestures, "
                 "control, proximity, perception, can, daemon, ros2, recorder, live_view, acknowledge)",
                 id="unknown-section"),
    pytest.param("control:\n  hand_lost_timeout_s: -0.3\n",
                 "c.yaml:2: control.hand_lost_timeout_s: -0.3 is out of range (must be > 0.0)", id="range"),
    pytest.param("control:\n  max_duration_s: long\n",
                 "c.yaml:2: control.max_duration_s: expected a number, got 'long'", id="wrong-type"),
    pytest.param("control: [1, 2]\n", "c.yaml:1: control: expected a mapping, got a list", id="section-type"),
    pytest.param(
        "gestures:\n  pointing:\n    directions:\n      N: {linear: 0.1, angular: 0.0}\n",
        "c.yaml:2: gestures.pointing: direction(s) NE, E, SE, S, SW, W, NW not mapped: give each a twist "
        "or 'disabled'",
        id="direction-not-mapped",
    ),
    pytest.param(
        "gestures:\n  pointing:\n    directions:\n      NNE: disabled\n",
        "c.yaml:4: gestures.pointing.directions.NNE: unknown direction 'NNE' "
        "(expected one of: N, NE, E, SE, S, SW, W, NW)",
        id="unknown-direction",
    ),
    pytest.param(
        "gestures:\n  pointing:\n    directions: {N: fast, NE: disabled, E: disabled, SE: disabled, "
        "S: disabled, SW: disabled, W: disabled, NW: disabled}\n",
        "c.yaml:3: gestures.pointing.directions.N: expected a twist {linear, angular} or 'disabled' "
        "(got 'fast')",
        id="bad-direction-value",
    ),
    pytest.param(
        "control:\n  max_angular_radps: 0.5\n  home: {max_angular_radps: 0.5}\n",
        # the twists are defaults: reported at the limit the file sets, naming the default
        "c.yaml:2: control.max_angular_radps: conflicts with the default "
        "gestures.pointing.directions.E.angular: -0.6 rad/s exceeds control.max_angular_radps (0.5)\n"
        "c.yaml:2: control.max_angular_radps: conflicts with the default "
        "gestures.pointing.directions.W.angular: 0.6 rad/s exceeds control.max_angular_radps (0.5)",
        id="twist-beyond-limits",
    ),
    pytest.param(
        "control: {rate_hz: 20}\n",  # a partial file: the separation term keeps its 50 Hz default
        "c.yaml:1: control.rate_hz: conflicts with the default proximity.separation.control_period_s: "
        "0.02 s is shorter than the control period 0.05 s (1 / control.rate_hz 20): set it to at least 0.05",
        id="partial-rate-vs-default-separation",
    ),
    pytest.param(
        "control:\n  max_linear_mps: 0.2\n",
        "c.yaml:1: control.home: max_linear_mps (0.3) exceeds control.max_linear_mps (0.2) "
        "(control.home is the default: not set in c.yaml)",
        id="partial-limit-vs-default-home",
    ),
    pytest.param(
        "control:\n  hand_lost_timeout_s: 0.8\n  max_duration_s: 0.5\n",
        "c.yaml:3: control.max_duration_s: 0.5 s must be greater than hand_lost_timeout_s (0.8 s)",
        id="timeouts-ordered",
    ),
    pytest.param(
        "control:\n  rate_hz: 10\n  hand_lost_timeout_s: 0.05\n",
        "c.yaml:3: control.hand_lost_timeout_s: 0.05 s is shorter than one control period "
        "(0.100 s at rate_hz 10)",
        id="timeout-below-period",
    ),
    pytest.param(
        "control:\n  max_linear_mps: 0.3\n  home:\n    max_linear_mps: 0.4\n",
        "c.yaml:3: control.home: max_linear_mps (0.4) exceeds control.max_linear_mps (0.3)",
        id="home-limit",
    ),
    pytest.param(
        "gestures:\n  open_palm: {action: estop, hold_s: 0.5}\n",
        "c.yaml:2: gestures.open_palm: an estop gesture must act within 0.15 s: hold_s is 0.5",
        id="estop-hold",
    ),
    pytest.param(
        "gestures:\n  fist: {action: navigate}\n",
        "c.yaml:2: gestures.fist: action 'navigate' needs pointing directions: only 'pointing' can navigate",
        id="navigate-without-directions",
    ),
    pytest.param("a: 1\na: 2\n", "c.yaml:2: a: duplicate key 'a' (first given at line 1)",
                 id="duplicate-key"),
    pytest.param("gestures:\n  fist:\n    action: home\n    action: stop\n",
                 "c.yaml:4: gestures.fist.action: duplicate key 'action' (first given at line 3)",
                 id="nested-duplicate-key"),
    pytest.param("gestures: {fist: [1, 2\n", None, id="broken-yaml"),
    pytest.param("", "c.yaml:1: the file is empty (expected a mapping)", id="empty"),
    pytest.param("# nothing but a comment\n", "c.yaml:1: the file is empty (expected a mapping)",
                 id="comment-only"),
    pytest.param("- 1\n- 2\n", "c.yaml:1: (top level): expected a mapping, got a list", id="top-level-list"),
    pytest.param("control: !!python/object:os.system {}\n",
                 "c.yaml:1: control: unsupported YAML tag 'tag:yaml.org,2002:python/object:os.system'",
                 id="unsafe-tag"),
    pytest.param("? [a, b]\n: 1\n", "c.yaml:1: (top level): keys must be plain scalars (no merge keys or "
                 "complex keys)", id="complex-key"),
]


@pytest.mark.parametrize(("text", "expected"), CASES)
def test_bad_config_gives_one_located_message(tmp_path: Path, text: str, expected: str | None) -> None:
    errors = errors_of(tmp_path, text)
    if expected is None:  # the parser's own wording; we pin file, line and kind
        assert len(errors) == 1 and errors[0].startswith("c.yaml:2: YAML syntax error: ")
    else:
        assert errors == expected.split("\n")


def test_every_error_is_listed(tmp_path: Path) -> None:
    errors = errors_of(tmp_path, "gestures:\n  fist: {action: hom}\ncontrol:\n  rate_hz: 0\n  bogus: 1\n")
    assert [e.split(": ")[1] for e in errors] == ["gestures.fist.action", "control.rate_hz", "control.bogus"]


def test_missing_file(tmp_path: Path) -> None:
    with pytest.raises(ConfigError) as info:
        load_config(tmp_path / "nope.yaml")
    assert info.value.errors == [f"{tmp_path / 'nope.yaml'}: file not found"]


def test_a_directory_is_not_a_file(tmp_path: Path) -> None:
    with pytest.raises(ConfigError) as info:
        load_config(tmp_path)
    assert info.value.errors[0].endswith(": is a directory, expected a YAML file")


def test_binary_file(tmp_path: Path) -> None:
    path = tmp_path / "b.yaml"
    path.write_bytes(b"\xff\xfe\x00garbage")
    with pytest.raises(ConfigError) as info:
        load_config(path)
    assert info.value.errors == [f"{path}: not a UTF-8 text file"]


def test_yaml_12_keeps_no_and_on_as_strings(tmp_path: Path) -> None:
    path = tmp_path / "y.yaml"
    path.write_text("a: no\nb: on\nc: 0o17\n", encoding="utf-8")
    assert load_yaml_with_lines(path).data == {"a": "no", "b": "on", "c": 15}


def test_lines_are_recorded_per_key(tmp_path: Path) -> None:
    path = tmp_path / "l.yaml"
    path.write_text("a:\n  b: 1\n  c:\n    - x\n    - y\n", encoding="utf-8")
    lines = load_yaml_with_lines(path).lines
    assert (lines[("a",)], lines[("a", "b")], lines[("a", "c", 1)]) == (1, 2, 5)


def test_overrides_merge_and_name_their_own_file(tmp_path: Path) -> None:
    good = load_config(overrides={"gestures": {"fist": {"action": "stop"}}})
    assert (good.gestures.fist.action, good.gestures.fist.hold_s) == (GestureAction.STOP, 1.0)
    with pytest.raises(ConfigError) as info:
        load_config(overrides={"control": {"rate_hz": -1}},
                    overrides_origins={("control", "rate_hz"): ("scenario.yaml", 7)})
    assert info.value.errors == ["scenario.yaml:7: control.rate_hz: -1 is out of range (must be >= 5.0)"]


def test_overrides_without_origins_are_named_as_such() -> None:
    with pytest.raises(ConfigError) as info:
        load_config(overrides={"control": {"rate_hz": -1}})
    assert info.value.errors == ["<overrides>:0: control.rate_hz: -1 is out of range (must be >= 5.0)"]


def test_none_means_the_reference_file() -> None:
    assert load_config() == load_config(default_config_path())


# --- the real CLI -----------------------------------------------------------------------------


def cli(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "supervisor", *args], capture_output=True, text=True, timeout=60, check=False
    )


def test_check_config_ok_prints_one_line_with_the_zones_then_each_drives_dead_man() -> None:
    run = cli("check-config", str(default_config_path()))
    summary, left, right = run.stdout.splitlines()
    assert (run.returncode, "protective" in summary) == (0, True)
    assert left.endswith(
        "left drive (node 1): EDS config/cia402_drive.eds, dead-man consumer heartbeat of 250 ms"
    )
    assert right.startswith("  right drive (node 2):")


def test_check_config_refuses_a_drive_without_dead_man_unless_declared(tmp_path: Path) -> None:
    eds = tmp_path / "no_dead_man.eds"  # the project's EDS without consumer heartbeat
    text = (default_config_path().parent / "cia402_drive.eds").read_text()
    eds.write_text(text[: text.index("[1016]")] + text[text.index("[1018]") :])
    drive = f"{{eds: {eds}, consumer_heartbeat_ms: 0}}"
    path = tmp_path / "drives.yaml"
    path.write_text(f"can:\n  left_drive: {drive}\n", encoding="utf-8")
    run = cli("check-config", str(path))
    assert run.returncode == 2
    assert "drives.yaml:2: can.left_drive: node 1: no dead-man: nothing on this drive stops it" in run.stderr
    assert "external_stop_chain: true" in run.stderr
    path.write_text(f"can:\n  left_drive: {drive[:-1]}, external_stop_chain: true}}\n", encoding="utf-8")
    run = cli("check-config", str(path))
    assert run.returncode == 0, run.stderr
    assert "left drive (node 1): EDS" in run.stdout
    assert "dead-man none; external stop chain declared (external_stop_chain: true)" in run.stdout


def test_check_config_bad_lists_every_error_and_exits_2(tmp_path: Path) -> None:
    path = tmp_path / "bad.yaml"
    path.write_text("gestures:\n  fist: {action: hom}\ncontrol:\n  rate_hz: 0\n", encoding="utf-8")
    run = cli("check-config", str(path))
    lines = run.stderr.splitlines()
    assert (run.returncode, run.stdout, len(lines), "Traceback" in run.stderr) == (2, "", 3, False)
    assert lines[0] == f"{path}:2: gestures.fist.action: unknown action 'hom' " \
        "(expected one of: estop, stop, home, navigate, reset, none)"


@pytest.mark.parametrize("text", ["", "a: [\n", "a: 1\na: 2\n"], ids=["empty", "broken", "duplicate"])
def test_check_config_never_tracebacks(tmp_path: Path, text: str) -> None:
    path = tmp_path / "x.yaml"
    path.write_text(text, encoding="utf-8")
    run = cli("check-config", str(path))
    assert (run.returncode, "Traceback" in run.stderr, run.stderr.startswith(str(path))) == (2, False, True)


def test_check_config_missing_file() -> None:
    run = cli("check-config", "/nonexistent/config.yaml")
    assert (run.returncode, run.stderr.splitlines()[0]) == (2, "/nonexistent/config.yaml: file not found")
