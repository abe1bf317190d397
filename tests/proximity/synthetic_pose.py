"""Pose landmarks built from known geometry: now product code, :mod:`supervisor.safety.standard_adult`
(the envelope projects a standard adult with it); re-exported for the proximity tests."""

from supervisor.safety.standard_adult import body_points, project_person, torso_centre

__all__ = ["body_points", "project_person", "torso_centre"]
