"""What each drive will really do when it must stop, from the config and its EDS (set-up path).

The safety envelope (:mod:`supervisor.safety.envelope`) must not assume a braking the drive
does not apply. This edge reads each drive's object dictionary and asks the boot configuration
(:mod:`supervisor.actuation.drive_setup`) what it will write there and read back:

* the quick stop ramps with the object :func:`~supervisor.actuation.drive_setup.quick_stop_object`
  names (0x6085; 0x6084 on a drive without it, such as the ADI AGV controller), holding the
  value :func:`~supervisor.actuation.drive_setup.planned_writes` puts there, converted back from
  counts/s² to m/s² at the wheel (so rounding to whole counts is in it);
* the controlled stop follows the acceleration limiter's ramp (``can.limits``) and the profile
  deceleration 0x6084, whichever is softer;
* the dead-man is :func:`~supervisor.actuation.drive_setup.dead_man` (consumer heartbeat where the
  EDS has 0x1016, else the RPDO deadline), or none.

A drive whose EDS cannot be read, or that has no object to quick-stop with, gets no model: the
boot configuration refuses it (``check-config`` lists why), and the envelope is computed for
the drives that remain (or the config's values when none does).
"""

from __future__ import annotations

from supervisor.actuation.drive_setup import (
    DeadManKind,
    dead_man,
    load_od,
    planned_writes,
    quick_stop_object,
)
from supervisor.actuation.kinematics import BaseGeometry
from supervisor.config.schema import SupervisorConfig
from supervisor.errors import DriveConfigError
from supervisor.safety.drive_model import DriveModel

_DEAD_MAN_KEYS = {
    DeadManKind.CONSUMER_HEARTBEAT: "consumer_heartbeat_ms",
    DeadManKind.RPDO_DEADLINE: "rpdo_deadline_ms",
}


def drive_models(cfg: SupervisorConfig) -> tuple[DriveModel, ...]:
    """One :class:`DriveModel` per drive whose EDS can be read and that can quick-stop."""
    can = cfg.can
    per_metre = BaseGeometry.from_config(can).counts_per_metre
    max_speed = (cfg.control.max_linear_mps, cfg.control.max_angular_radps)
    models = []
    for side, node_id in (("left", can.left_node_id), ("right", can.right_node_id)):
        setup = getattr(can, f"{side}_drive")
        try:
            od = load_od(setup, node_id)
        except DriveConfigError:
            continue  # refused by the boot configuration; check-config says why
        index = quick_stop_object(od)
        if index is None:
            continue
        written = {
            w.index: w.value for w in planned_writes(can, setup, node_id, max_speed, index) if w.subindex == 0
        }
        quick = written[index] / per_metre
        profile = written.get(0x6084)
        controlled = can.limits.stop_deceleration_mps2
        if profile is not None:
            controlled = min(controlled, profile / per_metre)
        man = dead_man(setup, od)
        key = _DEAD_MAN_KEYS.get(man.kind)
        source = (f"0x{index:04X} = {written[index]} counts/s² written at boot and read back"
                  + ("" if index == 0x6085 else "; the drive has no 0x6085"))  # fmt: skip
        models.append(DriveModel(
            side=side, node_id=node_id, dead_man_key=key,
            dead_man_s=None if key is None else man.ms / 1000.0,
            external_stop_chain=setup.external_stop_chain,
            quick_stop_mps2=quick, quick_stop_source=source, controlled_stop_mps2=controlled,
        ))  # fmt: skip
    return tuple(models)
