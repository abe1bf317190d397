"""Errors raised by the perception edge (setup-path only; the tick path reports faults).

::

    PerceptionError
     ├── SourceError   a frame source cannot be opened or read (names the device or file)
     └── ModelError    a model file is missing, has the wrong hash, or MediaPipe fails on it
          └── ModelLoadError   MediaPipe cannot load the file (bad input, not a run-time failure)

Every message names the thing that failed and, where it helps, what to do about it, so the CLI
can print it as one line without a traceback.
"""

from __future__ import annotations


class PerceptionError(Exception):
    """Base of every perception error."""


class SourceError(PerceptionError):
    """A camera, stream, video file or image cannot be opened or decoded."""


class ModelError(PerceptionError):
    """A MediaPipe model bundle is missing, corrupt, has the wrong SHA-256, or fails to load."""


class ModelLoadError(ModelError):
    """MediaPipe rejects a model file when loading it (corrupt, or the wrong kind of bundle)."""
