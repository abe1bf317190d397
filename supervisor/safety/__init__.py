"""The safety envelope: what this robot does in the worst case, computed from its config (pure).

A layer of its own between the edges and the pure stages: it runs the real evidence filter
(``smoothing``) and the real distance estimator (``proximity``) on synthetic input, and reads
the config and the core's zone formula. What each drive will really do comes in as a
:class:`~supervisor.safety.drive_model.DriveModel`, built at the edge from the drive's EDS
(:mod:`supervisor.actuation.drive_capabilities`). No I/O, no clock.
"""
