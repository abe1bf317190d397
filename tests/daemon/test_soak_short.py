"""The short soak: 24 s of the scripted operator through the real loop and daemon services.

The full run (``scripts/soak.py --minutes 10``) is not part of the suite; this one asserts that
after warm-up RSS grows by at most a few MiB and threads and file descriptors do not grow in a
way that stays (every sample of the second half above the first): on a loaded machine a reply
worker or a closing connection alive at one sample is not a leak, and once failed this test.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

SCRIPT = Path(__file__).resolve().parents[2] / "scripts" / "soak.py"


@pytest.mark.slow
def test_short_soak_shows_no_growth_in_memory_threads_or_fds() -> None:
    done = subprocess.run(
        [sys.executable, str(SCRIPT), "--minutes", "0.4", "--sample-s", "4",
         "--rss-tolerance-mib", "4", "--json"],
        capture_output=True, text=True, timeout=120, check=False,
    )  # fmt: skip

    assert done.returncode == 0, done.stdout + done.stderr
    line = next(x for x in done.stdout.splitlines() if x.startswith("samples: "))
    samples = json.loads(line.removeprefix("samples: "))
    assert len(samples) >= 5
    later = samples[len(samples) // 2 :]
    assert min(s["threads"] for s in later) <= samples[0]["threads"], samples
    assert min(s["fds"] for s in later) <= samples[0]["fds"], samples
    assert samples[-1]["ticks"] > samples[0]["ticks"] > 0  # the loop really ran
    assert samples[-1]["journal_lines"] > samples[0]["journal_lines"]  # and journaled events
