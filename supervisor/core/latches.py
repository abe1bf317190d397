"""Which failsafe rules are active and which hold the e-stop latch (pure).

The engine evaluates the rule table every tick and hands the active rows here: a row that turns
active or inactive is reported (``fault`` / ``fault_cleared``), a stopping row latches, and a
latch whose rule clears by itself (``AUTO_AFTER_CLEAR_TIME``) goes once the rule has been
inactive for ``proximity.auto_clear_after_s``. Only an accepted reset clears the rest.
"""

from __future__ import annotations

from collections.abc import Callable

from supervisor.core.fsm import Trigger
from supervisor.core.rules import RULES_BY_NAME, STARTUP, ClearClass, Rule, most_severe
from supervisor.vocabulary import elapsed

Emit = Callable[..., None]  # emit(kind, **data): one core event


class Latches:
    """The active rules, the latched causes (cause → latched at) and their auto-clear timers.

    Boots latched with cause ``startup``.
    """

    def __init__(self) -> None:
        self.latched: dict[str, float] = {STARTUP.name: float("-inf")}  # cause -> latched at
        self._inactive_since: dict[str, float] = {}  # auto-clear latches: cause -> empty since
        self.active: frozenset[str] = frozenset()

    @property
    def causes(self) -> tuple[str, ...]:
        """Causes holding the latch, most severe first (table order between equals)."""
        order = list(RULES_BY_NAME)
        return tuple(
            sorted(self.latched, key=lambda name: (-RULES_BY_NAME[name].severity, order.index(name)))
        )

    def worst(self) -> Rule | None:
        """The most severe latched rule, or None when nothing is latched."""
        return most_severe([RULES_BY_NAME[c] for c in self.latched])

    def report(self, active: tuple[Rule, ...], emit: Emit) -> None:
        """Emit ``fault`` for each rule that turned active, ``fault_cleared`` for each that cleared."""
        names = frozenset(r.name for r in active)
        for rule in active:
            if rule.name not in self.active:
                emit("fault", cause=rule.name, severity=rule.severity.name.lower())
        for name in sorted(self.active - names, key=list(RULES_BY_NAME).index):
            emit("fault_cleared", cause=name)
        self.active = names

    def update(self, active: tuple[Rule, ...], now: float, auto_after: float | None, emit: Emit) -> None:
        """Latch the stopping rules; drop auto-clear latches inactive for ``auto_after`` seconds."""
        names = {r.name for r in active}
        for rule in active:
            if rule.severity.latches:
                self.latched.setdefault(rule.name, now)
                self._inactive_since.pop(rule.name, None)
        for name in list(self.latched):
            rule = RULES_BY_NAME[name]
            if rule.clear is not ClearClass.AUTO_AFTER_CLEAR_TIME or auto_after is None or name in names:
                continue
            since = self._inactive_since.setdefault(name, now)
            if elapsed(since, now, auto_after):
                del self.latched[name]
                del self._inactive_since[name]
                emit("latch_cleared", cause=name, by=Trigger.AUTO_CLEAR.value)

    def clear(self) -> None:
        """An accepted reset: every latch goes."""
        self.latched.clear()
        self._inactive_since.clear()
