"""The ResetRequest filter: id, length, CRC, advancing counter, rising edge (time is an argument)."""

from __future__ import annotations

from hypothesis import given
from hypothesis import strategies as st

from supervisor.actuation.reset_panel import ResetRequestFilter, ResetVerdict
from supervisor.actuation.supervisor_frames import ResetFields, load_codec
from supervisor.config.can import CanConfig

CODEC = load_codec(CanConfig())
V = ResetVerdict


def _offer(f: ResetRequestFilter, counter: int, t: float, pressed: bool = True, **kw: object) -> ResetVerdict:
    frame = CODEC.encode_reset(ResetFields(pressed, counter), **kw)  # type: ignore[arg-type]
    return f.offer(frame.arbitration_id, frame.data, t)


def _filter() -> ResetRequestFilter:
    return ResetRequestFilter(CODEC, release_timeout_s=0.5)


def test_first_press_is_an_edge_and_holding_it_is_not() -> None:
    f = _filter()
    assert _offer(f, 7, 0.0) is V.ACCEPTED
    assert _offer(f, 8, 0.1) is V.HELD
    assert _offer(f, 9, 0.2) is V.HELD
    assert _offer(f, 10, 0.3, pressed=False) is V.RELEASED
    assert _offer(f, 11, 0.4) is V.ACCEPTED


def test_a_panel_that_sends_only_while_pressed_is_released_by_timeout() -> None:
    f = _filter()
    assert _offer(f, 1, 0.0) is V.ACCEPTED
    assert _offer(f, 2, 0.4) is V.HELD  # within the release timeout: still the same press
    assert _offer(f, 3, 1.0) is V.ACCEPTED  # 0.6 s without a pressed frame: a new press


def test_only_a_measured_gap_releases_a_held_button() -> None:
    f = _filter()
    assert _offer(f, 1, 10.0) is V.ACCEPTED
    # arrival unknown (stamped before a wall-clock step): the gap is not evidence of a release
    frame = CODEC.encode_reset(ResetFields(True, 2))
    assert f.offer(frame.arbitration_id, frame.data, 40.0, timing_known=False) is V.HELD
    assert _offer(f, 3, 40.02) is V.HELD  # measured from the unknown frame's tick, not from 10.0
    assert _offer(f, 4, 10.5) is V.HELD  # a stamp from the past does not run the filter's time back
    assert _offer(f, 5, 40.6) is V.ACCEPTED  # a real 0.58 s gap (no frame after 40.02) still releases


def test_wrong_id_bad_crc_and_malformed_frames_are_refused_and_change_nothing() -> None:
    f = _filter()
    assert _offer(f, 1, 0.0, frame_id=0x121) is V.WRONG_ID
    assert _offer(f, 1, 0.0, corrupt_crc=True) is V.BAD_CRC
    assert f.offer(CODEC.reset_id, b"\x01\x01\x00", 0.0) is V.MALFORMED
    assert _offer(f, 1, 0.0) is V.ACCEPTED  # none of them consumed the counter or the edge
    assert f.refused == {V.WRONG_ID: 1, V.BAD_CRC: 1, V.MALFORMED: 1}


def test_repeated_or_backward_counters_are_refused() -> None:
    f = _filter()
    assert _offer(f, 200, 0.0) is V.ACCEPTED
    assert _offer(f, 200, 0.1, pressed=False) is V.STALE_COUNTER  # repeated
    assert _offer(f, 150, 0.2, pressed=False) is V.STALE_COUNTER  # backwards
    assert _offer(f, 201, 0.3, pressed=False) is V.RELEASED
    assert _offer(f, 201, 0.4) is V.STALE_COUNTER  # a replay of a counter with the button pressed
    assert _offer(f, 2, 0.5) is V.ACCEPTED  # 201 -> 2 wraps around: forward by 57


@given(st.lists(st.tuples(st.integers(0, 255), st.booleans(), st.floats(0.0, 0.3)), max_size=60))
def test_never_two_accepts_without_a_release_between(frames: list[tuple[int, bool, float]]) -> None:
    f = ResetRequestFilter(CODEC, release_timeout_s=10.0)  # no release by time within this test
    t, pressed_since_accept = 0.0, False
    for counter, pressed, dt in frames:
        t += dt
        verdict = _offer(f, counter, t, pressed=pressed)
        if verdict is V.ACCEPTED:
            assert not pressed_since_accept
            pressed_since_accept = True
        elif verdict is V.RELEASED:
            pressed_since_accept = False


def test_a_forged_counter_jump_costs_the_genuine_panel_two_frames_not_a_lock_out() -> None:
    # a valid-CRC frame with the counter advanced by 127 once made every genuine frame stale
    f = _filter()
    assert _offer(f, 10, 0.0, pressed=False) is V.RELEASED  # the genuine panel, idle
    assert _offer(f, 137, 0.05, pressed=False) is V.RELEASED  # forged: +127, accepted as the counter
    assert _offer(f, 11, 0.1) is V.STALE_COUNTER  # the operator presses on the genuine panel
    assert _offer(f, 12, 0.2) is V.STALE_COUNTER
    assert _offer(f, 13, 0.3) is V.ACCEPTED  # three in a row, one by one: resynchronised, and pressed
    assert f.refused[V.RESYNCED] == 1  # detected and reported (status: reset refusals)
    assert _offer(f, 14, 0.4) is V.HELD and _offer(f, 13, 0.5) is V.STALE_COUNTER  # in sync again


def test_stale_frames_that_do_not_count_up_one_by_one_never_resync() -> None:
    f = _filter()
    assert _offer(f, 200, 0.0) is V.ACCEPTED
    for counter in (200, 200, 150, 199, 150, 151, 100, 101, 199, 100):  # repeats, replays, gaps
        assert _offer(f, counter, 0.1, pressed=False) is V.STALE_COUNTER
    assert V.RESYNCED not in f.refused
