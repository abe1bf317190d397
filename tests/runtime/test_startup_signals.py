"""SIGTERM/SIGINT before the loop runs: held, then handed to the loop; twice aborts at once."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap

from supervisor.runtime.startup_signals import StartupSignals


class _Loop:
    def __init__(self) -> None:
        self.stops: list[str] = []

    def request_stop(self, reason: str = "requested", exit_code: int = 0) -> None:
        self.stops.append(reason)


def test_a_signal_during_set_up_waits_for_the_loop_and_later_ones_go_straight_to_it() -> None:
    before = signal.getsignal(signal.SIGTERM)
    held = StartupSignals.install()
    try:
        os.kill(os.getpid(), signal.SIGTERM)  # handled in this (main) thread before kill returns
        assert held.pending == "SIGTERM"
        loop = _Loop()
        held.hand_over(loop)
        assert loop.stops == ["SIGTERM"]
        os.kill(os.getpid(), signal.SIGINT)
        assert loop.stops == ["SIGTERM", "SIGINT"]
    finally:
        held.restore()
    assert signal.getsignal(signal.SIGTERM) == before


def test_a_second_signal_before_the_loop_exists_takes_the_default_action() -> None:
    script = textwrap.dedent("""
        import os, signal, time
        from supervisor.runtime.startup_signals import StartupSignals
        StartupSignals.install()
        os.kill(os.getpid(), signal.SIGTERM)
        print("held", flush=True)
        os.kill(os.getpid(), signal.SIGTERM)
        time.sleep(5)
        print("survived", flush=True)
    """)
    done = subprocess.run(
        [sys.executable, "-c", script], capture_output=True, text=True, timeout=30, check=False
    )
    assert done.returncode == -signal.SIGTERM, done.stdout + done.stderr
    assert done.stdout.split() == ["held"]
