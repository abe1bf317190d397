"""Every error the supervisor raises on purpose: one tree, one root.

::

    SupervisorError                  root: a top-level handler catches this and nothing else
     ├── ConfigError                 a config or scenario file is unusable (.errors: FILE:LINE: path: what)
     ├── SourceError                 a camera, stream, video, image folder, scenario or evidence
     │                               log cannot be opened or read (the message names it)
     ├── ModelError                  a MediaPipe model is missing, has the wrong SHA-256, or fails
     │    └── ModelLoadError         MediaPipe rejects the file when loading it (bad input)
     ├── ManifestError               a labelled-photo MANIFEST.csv is unusable (FILE:LINE: column: what)
     ├── CacheError                  an ``evaluate --cache`` folder others could write (or not a folder)
     ├── BusError                    the CAN bus edge
     │    ├── BusOpenError           the configured interface/channel cannot be opened
     │    ├── DriveConfigError       a drive refused by its boot configuration (identity, SDO
     │    │    │                     abort or odd answer, missing object, no dead-man): drive_config
     │    │    └── DriveSilentError  the drive answered nothing: it stays 'waiting for boot-up'
     │    └── BootInterruptedError   a boot attempt stopped (the drive rebooted meanwhile, or the
     │                               daemon stops); never leaves the boot process's thread
     ├── DaemonStartError            a daemon service (control socket, metrics) cannot start
     ├── ControlSocketError          the control socket cannot be created (daemon) or reached (client)
     └── Ros2Error                   DDS refused the ros2 settings, or a sample could not be written
                                     (logged and counted by the publisher; never a stop)

These are setup-path errors: bad input or an unusable environment, reported as one line that
names the file, device or model, with no traceback (exit 2 for bad input, 1 for the rest). The
tick path never raises them: an edge that fails while running reports a
:class:`~supervisor.vocabulary.Fault` and the core stops. Any exception that is *not* a
``SupervisorError`` is a bug: it is logged with its traceback and ends in a stop.

To add an error, subclass the edge's class here (or :class:`SupervisorError` for a new edge),
give it a docstring that says when it is raised, and add it to the tree above and to the
README's list. This module imports nothing, so every layer may raise these.
"""

from __future__ import annotations


class SupervisorError(Exception):
    """Root of every error the supervisor raises deliberately."""


class ConfigError(SupervisorError):
    """A configuration or scenario file is unusable.

    Attributes:
        errors: one message per problem, each ``FILE:LINE: yaml.path: what is wrong``.
    """

    def __init__(self, errors: list[str]) -> None:
        self.errors = list(errors)
        super().__init__("\n".join(self.errors))


class SourceError(SupervisorError):
    """An evidence or frame source cannot be opened or decoded (names the device or file and line)."""


class ModelError(SupervisorError):
    """A MediaPipe model bundle is missing, corrupt, has the wrong SHA-256, or fails to load."""


class ModelLoadError(ModelError):
    """MediaPipe rejects a model file when loading it (corrupt, or the wrong kind of bundle)."""


class ManifestError(SupervisorError):
    """A labelled-photo ``MANIFEST.csv`` (``evaluate``) is unusable: the message names file and line."""


class CacheError(SupervisorError):
    """``evaluate --cache DIR`` names a folder that is a symlink, not a directory, not owned by the
    user, or writable by group or others (its files would be input from someone else)."""


class BusError(SupervisorError):
    """Base of the CAN bus edge's errors."""


class BusOpenError(BusError):
    """The configured CAN interface/channel could not be opened."""


class DriveConfigError(BusError):
    """A drive refused at boot; ``str()`` is the one-line reason naming node and object.

    Raised inside the boot configuration only; the daemon reports it as the latched fault
    ``drive_config`` (and keeps running, latched), ``check-config`` as an error (exit 2).
    """

    def __init__(self, node_id: int, message: str) -> None:
        super().__init__(f"node {node_id}: {message}")
        self.node_id = node_id


class DriveSilentError(DriveConfigError):
    """The drive did not answer an SDO request at all (not there, unpowered, still booting).

    The boot process (:mod:`supervisor.actuation.drive_boot`) keeps such a drive waiting for its
    boot-up message; it is not refused.
    """


class BootInterruptedError(BusError):
    """A drive's boot attempt stops: the drive rebooted meanwhile (its boot starts over) or the
    daemon stops. Raised and caught inside the boot process's thread only."""


class DaemonStartError(SupervisorError):
    """A daemon service cannot start (e.g. the control socket); the daemon must not run."""


class ControlSocketError(SupervisorError):
    """The control socket cannot be created (daemon side) or reached (client side)."""


class Ros2Error(SupervisorError):
    """Cyclone DDS refused the ``ros2`` settings, or a sample could not be written.

    Raised by :mod:`supervisor.ros2.link` only; the ROS 2 bridge logs and counts it and the robot
    runs on (DDS carries no safety function).
    """
