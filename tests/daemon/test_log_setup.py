"""Log lines: one line per record, JSON carrying the event's fields, level applied."""

from __future__ import annotations

import io
import json
import logging
from collections.abc import Callable, Iterator

import pytest

from supervisor.config.daemon import LogConfig
from supervisor.daemon.log_setup import JsonFormatter, TextFormatter, configure_logging


def _record(message: str, **extra: object) -> logging.LogRecord:
    record = logging.LogRecord("supervisor.test", logging.INFO, __file__, 1, message, (), None)
    for key, value in extra.items():
        setattr(record, key, value)
    return record


def test_json_lines_carry_the_event_fields() -> None:
    event = {"t": 1.5, "kind": "transition", "from": "idle", "to": "estop", "cause": "bus_error"}

    line = JsonFormatter().format(_record("transition idle -> estop", event=event))

    parsed = json.loads(line)
    assert "\n" not in line
    assert parsed["level"] == "info" and parsed["msg"] == "transition idle -> estop"
    assert parsed["to"] == "estop" and parsed["cause"] == "bus_error" and parsed["ts"].endswith("Z")


def test_text_lines_stay_on_one_line_even_with_a_traceback() -> None:
    try:
        raise ValueError("boom")
    except ValueError:
        import sys

        record = logging.LogRecord("x", logging.ERROR, __file__, 1, "failed", (), sys.exc_info())

    line = TextFormatter().format(record)

    assert "\n" not in line and "ValueError: boom" in line and " ERROR x: failed" in line


@pytest.fixture
def stderr(monkeypatch: pytest.MonkeyPatch) -> Iterator[Callable[[], io.StringIO]]:
    """Call it in the test to catch what the daemon's log handler writes (pytest's own capture
    replaces sys.stderr between set-up and the call); the root logger as it was afterwards."""

    def catch() -> io.StringIO:
        stream = io.StringIO()
        monkeypatch.setattr("sys.stderr", stream)
        return stream

    root = logging.getLogger()
    before = list(root.handlers)
    try:
        yield catch
    finally:
        for handler in list(root.handlers):
            if handler not in before:
                root.removeHandler(handler)
        root.setLevel(logging.WARNING)
        logging.getLogger("canopen").setLevel(logging.NOTSET)


def test_configure_logging_replaces_its_handler_and_sets_the_level(stderr: Callable[[], io.StringIO]) -> None:
    stream = stderr()
    configure_logging(LogConfig.model_validate({"level": "warning", "format": "json"}))
    configure_logging(LogConfig.model_validate({"level": "warning", "format": "json"}))
    logging.getLogger("supervisor.test").info("hidden")
    logging.getLogger("supervisor.test").warning("shown")

    assert len([h for h in logging.getLogger().handlers if h.get_name() == "gesture-supervisor"]) == 1
    assert [json.loads(x)["msg"] for x in stream.getvalue().splitlines()] == ["shown"]


def test_canopen_chatter_is_hidden_at_info_and_shown_at_debug(stderr: Callable[[], io.StringIO]) -> None:
    stream = stderr()
    configure_logging(LogConfig.model_validate({"level": "info"}))
    logging.getLogger("canopen.sdo.server").info("Expedited upload for 0x1000:00")
    logging.getLogger("supervisor.test").info("ours")
    configure_logging(LogConfig.model_validate({"level": "debug"}))
    logging.getLogger("canopen.sdo.server").info("shown when debugging")

    lines = stream.getvalue().splitlines()
    assert [line.split(": ", 1)[1] for line in lines] == ["ours", "shown when debugging"]
