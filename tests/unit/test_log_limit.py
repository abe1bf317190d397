"""The log limiter for what a remote peer can cause: a burst, then one line per gap, all counted."""

from __future__ import annotations

from supervisor.log_limit import LogLimiter, suffix


def test_a_burst_then_one_line_per_gap_and_the_next_line_says_how_many_were_left_out() -> None:
    limiter = LogLimiter(burst=3, gap_s=10.0)
    admitted = [limiter.admit("flood", t * 0.001) for t in range(1000)]  # 1000 events in one second
    assert admitted[:3] == [0, 0, 0] and all(a is None for a in admitted[3:])
    assert limiter.admit("flood", 11.0) == 997  # the line after the gap names the suppressed ones
    assert limiter.counts["flood"] == 1001 and limiter.suppressed["flood"] == 997
    assert suffix(997) == " (+997 similar not logged)" and suffix(0) == ""


def test_keys_are_limited_apart() -> None:
    limiter = LogLimiter(burst=1, gap_s=10.0)
    assert limiter.admit("a", 0.0) == 0 and limiter.admit("a", 0.1) is None
    assert limiter.admit("b", 0.1) == 0  # another kind of event still gets its line
