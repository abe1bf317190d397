"""When a command is worth a ``command`` event, and what the event says (pure).

Homing changes its twist every tick and a person walking in the warning zone changes the speed
scale with every frame: a change smaller than :data:`COMMAND_EVENT_RESOLUTION` is not reported.
"""

from __future__ import annotations

from supervisor.vocabulary import CommandAction, MotionCommand


class CommandReporter:
    """Remembers the last command that got an event."""

    def __init__(self) -> None:
        self._reported: MotionCommand | None = None

    def report(self, command: MotionCommand) -> dict[str, object] | None:
        """The ``command`` event's data when ``command`` differs enough from the last one reported."""
        if not _reportable_change(self._reported, command):
            return None
        self._reported = command
        return _command_data(command)


# Smaller changes of a twist or speed scale are not worth an event (homing changes every tick).
COMMAND_EVENT_RESOLUTION = 0.05


def _reportable_change(old: MotionCommand | None, new: MotionCommand) -> bool:
    if old is None or (old.action, old.direction, old.cause) != (new.action, new.direction, new.cause):
        return True
    if new.action not in (CommandAction.NAVIGATE, CommandAction.HOME):
        return False
    return any(
        abs(a - b) > COMMAND_EVENT_RESOLUTION
        for a, b in ((old.linear, new.linear), (old.angular, new.angular), (old.speed_scale, new.speed_scale))
    )


def _command_data(command: MotionCommand, digits: int = 4) -> dict[str, object]:
    if command.action in (CommandAction.NAVIGATE, CommandAction.HOME):
        data: dict[str, object] = {"action": command.action.value}
        if command.direction is not None:
            data["direction"] = command.direction.value
        data.update(
            linear=round(command.linear, digits) + 0.0,  # + 0.0: no -0.0 in the output
            angular=round(command.angular, digits) + 0.0,
            speed_scale=round(command.speed_scale, digits),
        )
        return data
    return {"action": command.action.value, "cause": command.cause}
