"""The state machine and the failsafe rule table, drawn from the tables themselves (pure).

:func:`fsm_mermaid` renders :data:`~supervisor.core.fsm.TRANSITIONS` as a mermaid state diagram
(states, triggers, guards); :func:`rules_table` renders :data:`~supervisor.core.rules.RULES` as a
markdown table (rule, condition, severity, latch class, how it clears). ``gesture-supervisor
explain`` prints or updates them; a test fails when the copies in ``README.md`` and ``docs/``
no longer match the code.
"""

from __future__ import annotations

from supervisor.core.fsm import TRANSITIONS
from supervisor.core.rules import RULES, ClearClass
from supervisor.vocabulary import State

_CLEARS = {
    ClearClass.ON_RESET: "an accepted reset (operator), once the condition is false",
    ClearClass.AUTO_AFTER_CLEAR_TIME: "by itself once the condition was false for "
    "`proximity.auto_clear_after_s` (when set; e-stop is left when no other latch holds), or an "
    "accepted reset once the condition is false",
    ClearClass.WHEN_INACTIVE: "as soon as the condition is false (never latched)",
}


def fsm_mermaid() -> str:
    """A fenced mermaid ``stateDiagram-v2`` block: one arrow per transition row."""
    lines = ["```mermaid", "stateDiagram-v2", f"    [*] --> {State.ESTOP.value}: boot (cause startup)"]
    for row in TRANSITIONS:
        guard = f" [{row.condition}]" if row.condition else ""
        lines.append(f"    {row.source.value} --> {row.dest.value}: {row.trigger.value}{guard}")
    lines.append("```")
    return "\n".join(lines) + "\n"


def rules_table() -> str:
    """A markdown table, one row per failsafe rule in table order (earlier wins a tie)."""
    lines = [
        "| rule | active while | severity | latch class | clears |",
        "| --- | --- | --- | --- | --- |",
    ]
    for rule in RULES:
        latch = rule.clear.value if rule.severity.latches else "not latched"
        lines.append(
            f"| `{rule.name}` | {rule.condition} | {rule.severity.name.lower()} | {latch} "
            f"| {_CLEARS[rule.clear]} |"
        )
    return "\n".join(lines) + "\n"
