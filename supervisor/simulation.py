"""``gesture-supervisor simulate``: a scenario's timeline through a fresh core, on an ideal base.

The core is stepped at every evidence frame; the commanded twist moves an ideal differential base
(:meth:`Pose2D.moved`, the project's one pose integrator), so that ``home`` really drives back.
Pure: the scenario is read before (:func:`supervisor.files.scenario.load_scenario`).
"""

from __future__ import annotations

from collections.abc import Iterator

from supervisor.config.schema import SupervisorConfig
from supervisor.core.engine import SupervisorCore
from supervisor.files.scenario import Scenario
from supervisor.vocabulary import CommandAction, MotionCommand, Pose2D

_MOVING = (CommandAction.NAVIGATE, CommandAction.HOME)


def run_scenario(scenario: Scenario, config: SupervisorConfig) -> Iterator[dict[str, object]]:
    """Run ``scenario`` through a fresh core; yield the ``simulate`` JSON objects.

    One object per event (``transition``, ``command``, ``fault``, ``fault_cleared``,
    ``latch_cleared``, ``reset``) and a final ``summary``.
    """
    core = SupervisorCore(config)
    pose = Pose2D()
    command = MotionCommand(CommandAction.ESTOP)
    last_t = 0.0
    counts = {"transition": 0, "command": 0}
    for t in scenario.frame_times():
        if command.action in _MOVING:
            pose = pose.moved(command.linear * (t - last_t), command.angular * (t - last_t))
        last_t = t
        result = core.step(scenario.inputs_at(t, odometry=pose), t)
        command = result.command
        for event in result.events:
            if event.kind in counts:
                counts[event.kind] += 1
            yield event.as_dict()
    yield {
        "kind": "summary",
        "final_state": core.state.value,
        "transitions": counts["transition"],
        "commands": counts["command"],
        "causes": list(core.latched_causes),
        "pose": {"x": round(pose.x, 3), "y": round(pose.y, 3), "theta": round(pose.theta, 3)},
    }
