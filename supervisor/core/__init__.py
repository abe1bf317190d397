"""The pure decision core: failsafe rules, state machine, homing, ISO/TS 15066 zone policy.

Import what you need from its modules (``from supervisor.core.engine import SupervisorCore``);
the package itself imports nothing, so that reading the zone policy does not build a machine.
"""
