"""One incident recording written as MCAP, through the Foxglove SDK's writer (writer thread)."""

from __future__ import annotations

import shutil
import time
from collections.abc import Iterable
from pathlib import Path

import foxglove

from supervisor.recording.channels import ChannelSet
from supervisor.recording.messages import Item

_FULL_BELOW_BYTES = 1024 * 1024
_YIELD_EVERY = 32  # messages written between two voluntary GIL releases (~0.3 ms of work)


def write_recording(path: Path, items: Iterable[Item]) -> None:
    """Write ``items`` (in time order) to ``path``; a context of its own, so nothing else sees them.

    Raises:
        OSError: the file cannot be written; on a (nearly) full disk it says so and how much is free.
        Exception: whatever else the SDK raises (the caller counts it).
    """
    context = foxglove.Context()
    writer = foxglove.open_mcap(path, allow_overwrite=True, context=context)
    channels = ChannelSet(context)
    try:
        for n, item in enumerate(items):
            channels.log(item)
            if n % _YIELD_EVERY == _YIELD_EVERY - 1:
                # give the GIL back: a thread that waits for it (the control loop waking for
                # its tick) would otherwise wait up to the switch interval (5 ms) per wake-up
                time.sleep(0)
    finally:
        channels.close()
        try:
            writer.close()
        except Exception as exc:
            # the SDK's error names its own state ("attempted another write after a write method
            # failed"), not the disk's: say what the disk has left
            try:
                free = shutil.disk_usage(path.parent).free
            except OSError:
                raise exc from None
            if free < _FULL_BELOW_BYTES:
                raise OSError(f"the disk is full ({free // 1024} KiB free in {path.parent}): {exc}") from exc
            raise
