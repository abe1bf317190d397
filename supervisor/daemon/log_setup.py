"""Process logging for the daemon: one line per event, ``text`` for people or ``json`` for shippers.

Under systemd stderr goes to journald, which adds its own timestamp; the text format keeps one
anyway so that a log copied elsewhere still reads. Events from the core carry their fields in
``extra={"event": {...}}``; the JSON format puts them at the top level of the line.
"""

from __future__ import annotations

import json
import logging
import sys
import time

from supervisor.config.daemon import LogConfig, LogFormat

_HANDLER_NAME = "gesture-supervisor"


class JsonFormatter(logging.Formatter):
    """``{"ts": ..., "level": ..., "logger": ..., "msg": ..., <event fields>}`` on one line."""

    def format(self, record: logging.LogRecord) -> str:
        line: dict[str, object] = {
            "ts": time.strftime("%Y-%m-%dT%H:%M:%S", time.gmtime(record.created))
            + f".{int(record.msecs):03d}Z",
            "level": record.levelname.lower(),
            "logger": record.name,
            "msg": record.getMessage(),
        }
        event = getattr(record, "event", None)
        if isinstance(event, dict):
            line.update({k: v for k, v in event.items() if k not in line})
        if record.exc_info:
            line["exc"] = self.formatException(record.exc_info).replace("\n", " | ")
        return json.dumps(line, default=str)


class TextFormatter(logging.Formatter):
    """``2026-12-12T06:40:01.123Z INFO supervisor.runtime...: message`` (tracebacks kept on one line)."""

    def __init__(self) -> None:
        super().__init__("%(asctime)s.%(msecs)03dZ %(levelname)s %(name)s: %(message)s", "%Y-%m-%dT%H:%M:%S")
        self.converter = time.gmtime

    def format(self, record: logging.LogRecord) -> str:
        return super().format(record).replace("\n", " | ")


def configure_logging(cfg: LogConfig) -> None:
    """Install the daemon's stderr handler on the root logger (replacing an earlier one)."""
    root = logging.getLogger()
    for handler in list(root.handlers):
        if handler.get_name() == _HANDLER_NAME:
            root.removeHandler(handler)
    handler = logging.StreamHandler(sys.stderr)
    handler.set_name(_HANDLER_NAME)
    handler.setFormatter(JsonFormatter() if cfg.format is LogFormat.JSON else TextFormatter())
    root.addHandler(handler)
    apply_level(cfg)


# libraries that log every step at INFO (canopen: one line per SDO transfer, 60 at a boot, more
# from the in-process simulated drives); ours log what the boot configured. DEBUG shows them.
_CHATTY_LIBRARIES = ("canopen",)


def apply_level(cfg: LogConfig) -> None:
    """Set the root level (also used by a live reload)."""
    level = cfg.level.value.upper()
    logging.getLogger().setLevel(level)
    for name in _CHATTY_LIBRARIES:
        logging.getLogger(name).setLevel(logging.DEBUG if level == "DEBUG" else logging.WARNING)
