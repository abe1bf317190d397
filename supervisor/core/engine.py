"""The decision core: ``SupervisorCore(config).step(inputs, now) -> StepResult`` (pure).

One tick, in this order:

1. interpret the inputs (:mod:`supervisor.core.observation`): fresh evidence, held gesture,
   nearest person, zone memory, speed scale;
2. evaluate every failsafe rule (:mod:`supervisor.core.rules`); latch the stopping ones;
   auto-clear proximity latches whose zone stayed empty long enough
   (:mod:`supervisor.core.latches`);
3. a latch moves any state to ``estop`` in one step; in ``estop`` a reset request
   (:mod:`supervisor.core.reset_request`) is accepted only when no stopping rule is active,
   and lands in ``idle``;
4. otherwise the gesture part of the state machine (:mod:`supervisor.core.fsm`) runs:
   confirmation, hold-to-run executing, homing;
5. the command follows from the state; an event is emitted for every transition, command change
   (:mod:`supervisor.core.command_events`), rule raised or cleared and reset request.

No clock, no I/O, no threads: the same inputs and times give the same outputs. Tick-path.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from supervisor.config.gestures import PointingBinding, Twist
from supervisor.config.schema import SupervisorConfig
from supervisor.core.command_events import CommandReporter
from supervisor.core.fsm import Trigger, next_state
from supervisor.core.homing import clamp, home_step
from supervisor.core.latches import Latches
from supervisor.core.observation import (
    Held,
    HoldTracker,
    Observation,
    ZoneMemory,
    zone_flags,
)
from supervisor.core.reset_request import ResetRequests
from supervisor.core.rules import PROXIMITY_STOP, STARTUP, Rule, evaluate
from supervisor.core.zones import ZoneDistances, effective_separation, separation_distances
from supervisor.vocabulary import (
    CommandAction,
    Direction,
    Event,
    Gesture,
    GestureAction,
    MotionCommand,
    Pose2D,
    State,
    StepResult,
    TickInputs,
    elapsed,
)


class SupervisorCore:
    """The pure safety decision core. Boots in ``estop`` with cause ``startup``.

    Not thread-safe: one owner calls :meth:`step` once per control tick with a non-decreasing
    ``now``.
    """

    def __init__(self, config: SupervisorConfig) -> None:
        self.config = config
        self.zones: ZoneDistances = separation_distances(config.proximity, config.can.limits)
        self._state = State.ESTOP
        self._holds = HoldTracker(config.gestures)
        self._zone = ZoneMemory(config.proximity.lost_in_zone_timeout_s)
        self._latches = Latches()
        self._resets = ResetRequests()
        self._motion = _Motion()
        self._commands = CommandReporter()
        self._start_pose: Pose2D | None = None
        self._events: list[Event] = []
        self._now = float("-inf")

    # --- public ---------------------------------------------------------------------------

    @property
    def state(self) -> State:
        """The controller state."""
        return self._state

    @property
    def latched_causes(self) -> tuple[str, ...]:
        """Causes holding the e-stop latch, most severe first."""
        return self._latches.causes

    @property
    def start_pose(self) -> Pose2D | None:
        """The pose ``home`` returns to: the first odometry seen."""
        return self._start_pose

    @property
    def at_safe_point(self) -> bool:
        """True when nothing is moving or about to move (idle or estop): a config may change."""
        return self.state in (State.IDLE, State.ESTOP)

    def reconfigure(self, config: SupervisorConfig) -> None:
        """Use ``config`` from the next tick on, keeping state, latches, holds and the start pose.

        Setup-path (a live reload): call it only between ticks and at a safe point, so that no
        command in progress changes its meaning.

        Raises:
            RuntimeError: not at a safe point (confirming, executing or homing).
        """
        if not self.at_safe_point:
            raise RuntimeError(f"cannot change the configuration while {self.state.value}")
        self.config = config
        self.zones = separation_distances(config.proximity, config.can.limits)
        self._holds.use(config.gestures)
        self._zone.use(config.proximity.lost_in_zone_timeout_s)

    def step(self, inputs: TickInputs, now: float) -> StepResult:
        """Decide one tick.

        Args:
            inputs: everything known at this tick (evidence, faults, reset request, odometry).
            now: the tick time, seconds on the same clock as ``inputs.evidence_t``.

        Returns:
            The state after the tick, the command for the drives, and what happened.

        Raises:
            AssertionError: only for a bug in the transition table (the table tests rule it out);
                the loop treats any exception as an e-stop.
        """
        clock_ok = math.isfinite(now)
        # time never runs backwards inside the core, so no timer can be wound back
        if not clock_ok:
            now = self._now if math.isfinite(self._now) else 0.0
        now = max(now, self._now)
        self._now = now
        self._events = []
        odometry = inputs.odometry if _finite_pose(inputs.odometry) else None
        if self._start_pose is None and odometry is not None:
            self._start_pose = odometry
        obs = self._observe(inputs, now, clock_ok)
        active = evaluate(obs)
        self._latches.report(active, self._emit)
        self._latches.update(active, now, self.config.proximity.auto_clear_after_s, self._emit)

        if self._latches.latched and self.state is not State.ESTOP:
            worst = self._latches.worst()
            self._fire(Trigger.FAILSAFE, worst.name if worst is not None else None)
        reset = self._resets.poll(inputs.reset_requested, obs.held, obs.now)
        if self.state is State.ESTOP:
            self._estop_tick(active, reset)
        else:
            if reset is not None:
                self._emit("reset", source=reset, accepted=False, reason="not latched")
            self._gesture_tick(obs, odometry)

        command = self._make_command(obs)
        command_data = self._commands.report(command)
        if command_data is not None:
            self._emit("command", **command_data)
        causes = self.latched_causes + tuple(
            r.name for r in active if not r.severity.latches and r.name not in self._latches.latched
        )
        blocking = _stopping(active)
        return StepResult(self.state, command, tuple(self._events), obs.speed_scale, causes, blocking)

    # --- 1. inputs ------------------------------------------------------------------------

    def _observe(self, inputs: TickInputs, now: float, clock_ok: bool) -> Observation:
        ctl = self.config.control
        t = inputs.evidence_t
        # persons from an earlier frame (the pose could not keep up) carry that frame's time: an
        # old distance is stale evidence like an old hand, never "nobody there"
        persons_t = t if inputs.persons_t is None else inputs.persons_t

        def recent(seen_t: float | None) -> bool:
            # from the future means two clocks disagree: as untrustworthy as stale (NaN too)
            return seen_t is not None and -ctl.period_s <= now - seen_t <= ctl.evidence_stale_timeout_s

        fresh = clock_ok and recent(t) and recent(persons_t)
        held = self._holds.update(inputs.hand if fresh else None, now)
        if fresh:
            assert persons_t is not None  # recent(None) is False
            nearest = effective_separation(inputs.persons, now - persons_t, self.zones)
            inside = self._zone.update(nearest, self.zones.protective_m, now)
        else:
            nearest, inside = None, self._zone.inside
        was_warning = "person_in_warning_zone" in self._latches.active
        warning, scale, limit = zone_flags(nearest, inside, self.zones, was_warning)
        return Observation(
            now, t, fresh, inputs.faults, held, nearest, inside, warning, scale, inputs.remote_estop is True,
            limit,
        )

    # --- 3. e-stop and reset --------------------------------------------------------------

    def _estop_tick(self, active: tuple[Rule, ...], reset: str | None) -> None:
        if reset is not None:
            blockers = _stopping(active)
            if blockers:
                self._emit("reset", source=reset, accepted=False, reason="active: " + ", ".join(blockers))
                return
            self._emit("reset", source=reset, accepted=True, cleared=list(self.latched_causes))
            self._latches.clear()
            self._fire(Trigger.RESET, Trigger.RESET.value)
        elif not self._latches.latched:
            self._fire(Trigger.AUTO_CLEAR)

    # --- 4. gestures ----------------------------------------------------------------------

    def _gesture_tick(self, obs: Observation, odometry: Pose2D | None) -> None:
        held, now = obs.held, obs.now
        # a gesture held since before idle began (across a reset or a stop) must be released first
        if self.state is State.IDLE and held is not None and self._navigable(held):
            if held.since >= self._motion.idle_since:
                self._motion.candidate = held.gesture
                self._motion.candidate_action = held.action
                self._motion.confirm_since = now
                self._fire(Trigger.GESTURE_SEEN)
            elif self._motion.ignored_since != held.since:  # say why nothing happens, once per hold
                self._motion.ignored_since = held.since
                why = "held since before idle began: lower your hand first, then show it again"
                self._emit("gesture_ignored", gesture=held.gesture.value, reason=why)
        # timers that need the gesture to be *seen* run on capture time: a frozen frame confirms nothing
        seen_at = now if obs.evidence_t is None else min(now, obs.evidence_t)
        if self.state is State.CONFIRMING:
            self._confirming_tick(held, now, seen_at)
        if self.state is State.EXECUTING:
            self._executing_tick(held, now, seen_at)
        elif self.state is State.HOME:
            self._home_tick(held, now, odometry)

    def _navigable(self, held: Held) -> bool:
        if held.action is GestureAction.HOME:
            return True
        return held.action is GestureAction.NAVIGATE and self._pointing_twist(held) is not None

    def _pointing_twist(self, held: Held) -> Twist | None:
        binding = held.binding
        return binding.twist_for(held.direction) if isinstance(binding, PointingBinding) else None

    def _confirming_tick(self, held: Held | None, now: float, seen_at: float) -> None:
        if held is None or (held.gesture is self._motion.candidate and not self._navigable(held)):
            self._fire(Trigger.GESTURE_LOST)
        elif held.gesture is not self._motion.candidate:
            self._fire(Trigger.GESTURE_CHANGED)
        elif elapsed(self._motion.confirm_since, seen_at, held.binding.hold_s):
            self._motion.motion_since = self._motion.last_seen = now
            self._motion.twist, self._motion.direction = (0.0, 0.0), None
            self._fire(Trigger.HOLD_ELAPSED)

    def _stop_gesture(self, held: Held | None, now: float) -> bool:
        return held is not None and held.action is GestureAction.STOP and held.hold_elapsed(now)

    def _executing_tick(self, held: Held | None, now: float, seen_at: float) -> None:
        ctl = self.config.control
        if self._stop_gesture(held, now):
            self._fire(Trigger.STOP_GESTURE)
        elif elapsed(self._motion.motion_since, now, ctl.max_duration_s):
            self._fire(Trigger.MAX_DURATION)
        elif held is not None and held.gesture is self._motion.candidate:
            twist = self._pointing_twist(held)
            if twist is not None:
                self._motion.last_seen = seen_at
                self._motion.twist, self._motion.direction = (twist.linear, twist.angular), held.direction
            else:  # pointing a disabled way: no motion that way, and the hold-to-run timer runs
                self._motion.twist, self._motion.direction = (0.0, 0.0), held.direction
        if self.state is State.EXECUTING and elapsed(self._motion.last_seen, now, ctl.hand_lost_timeout_s):
            self._fire(Trigger.HAND_LOST)

    def _home_tick(self, held: Held | None, now: float, odometry: Pose2D | None) -> None:
        home = self.config.control.home
        if self._stop_gesture(held, now):
            self._fire(Trigger.STOP_GESTURE)
        elif odometry is None or self._start_pose is None:
            self._fire(Trigger.ODOMETRY_MISSING)
        elif elapsed(self._motion.motion_since, now, home.timeout_s):
            self._fire(Trigger.HOME_TIMEOUT)
        else:
            result = home_step(odometry, self._start_pose, home)
            if result.reached:
                self._fire(Trigger.HOME_REACHED)
            else:
                self._motion.twist, self._motion.direction = (result.linear, result.angular), None

    # --- 5. command and events ------------------------------------------------------------

    def _make_command(self, obs: Observation) -> MotionCommand:
        state = self.state
        scale = obs.speed_scale
        if state is State.ESTOP:
            worst = self._latches.worst()
            cause = worst.name if worst is not None else PROXIMITY_STOP.name
            action = worst.severity.command if worst is not None else CommandAction.STOP
            return MotionCommand(action, speed_scale=scale, cause=cause)
        if state in (State.EXECUTING, State.HOME):
            ctl = self.config.control
            if obs.speed_limit_mps is not None:  # SSM: the fastest wheel within the allowed speed
                lin, ang = self._motion.twist
                wheel = abs(lin) + abs(ang) * self.config.can.track_width_m / 2.0
                scale = 1.0 if wheel <= obs.speed_limit_mps else obs.speed_limit_mps / wheel
            linear = clamp(self._motion.twist[0] * scale, ctl.max_linear_mps)
            angular = clamp(self._motion.twist[1] * scale, ctl.max_angular_radps)
            action = CommandAction.NAVIGATE if state is State.EXECUTING else CommandAction.HOME
            return MotionCommand(action, linear, angular, self._motion.direction, scale)
        return MotionCommand(CommandAction.STOP, speed_scale=scale, cause=self._motion.stop_cause)

    def _fire(self, trigger: Trigger, cause: str | None = None) -> None:
        source = self.state
        try:
            dest = next_state(source, trigger, self._motion.candidate_action)
        except KeyError:
            raise AssertionError(f"core bug: {trigger} fired in {source}") from None  # caught by table tests
        if dest is None:
            raise AssertionError(f"core bug: {trigger} refused by its guard in {source}")
        self._state = dest
        cause = cause or trigger.value
        if dest is State.IDLE:
            self._motion.idle_since = self._now
            self._motion.stop_cause = cause
            self._motion.candidate = None
            self._motion.candidate_action = None
        self._emit("transition", **{"from": source.value, "to": dest.value, "cause": cause})

    def _emit(self, kind: str, **data: object) -> None:
        self._events.append(Event(self._now, kind, data))


@dataclass(slots=True)
class _Motion:
    """What the gesture part of the machine remembers between ticks."""

    idle_since: float = float("-inf")  # a gesture held since before idle began must be released first
    confirm_since: float = 0.0  # confirming began
    candidate: Gesture | None = None  # the gesture being confirmed or executed
    candidate_action: GestureAction | None = None  # what it is mapped to (the table's guards)
    motion_since: float = 0.0  # executing or homing began (max duration, home timeout)
    last_seen: float = 0.0  # capture time the candidate was last seen pointing (hand lost)
    twist: tuple[float, float] = (0.0, 0.0)  # (linear, angular) before the speed scale
    direction: Direction | None = None
    stop_cause: str = STARTUP.name  # why the machine last came to idle
    ignored_since: float | None = None  # the hold a "lower your hand first" was said for


def _finite_pose(pose: Pose2D | None) -> bool:
    return pose is not None and math.isfinite(pose.x + pose.y + pose.theta)


def _stopping(active: tuple[Rule, ...]) -> tuple[str, ...]:
    """The active rules that latch a stop, most severe first (table order between equals)."""
    return tuple(r.name for r in sorted((r for r in active if r.severity.latches), key=lambda r: -r.severity))
