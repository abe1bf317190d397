"""Measuring recognition on labelled photos, the way the safety policy weighs errors.

- :mod:`.manifest`: read a ``MANIFEST.csv`` of labelled photos.
- :mod:`.runner`: photos through the real pipeline (:class:`~.runner.Sighting`), then classified.
- :mod:`.scoring`: missed stop, false motion, false stop, recall, confusion; per source (pure).
- :mod:`.loso`: leave-one-source-out choice of the fitted borders.
- :mod:`.distance`: every photo as the camera model's frame of an operator at 1.5-4 m.
- :mod:`.text`, :mod:`.plot`: tables and the picture.

The user command is ``gesture-supervisor evaluate`` (:mod:`supervisor.cli.evaluate`).
"""
