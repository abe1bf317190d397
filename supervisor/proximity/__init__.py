"""Human proximity from pose (pure): metric distance per person, tracking, ISO/TS 15066 zones.

Modules:

* :mod:`~supervisor.proximity.landmarks`: ``PoseLandmarks``, the pose value the perception edge
  builds from MediaPipe's result;
* :mod:`~supervisor.proximity.camera`: ``CameraGeometry`` (pinhole, optional mounting);
* :mod:`~supervisor.proximity.distance`: ``estimate_person_distance`` → ``DistanceEstimate``;
* :mod:`~supervisor.proximity.tracker`: ``DistanceTracker``, one Kalman filter per person;
* :mod:`~supervisor.proximity.people`: ``observe_people``, poses of a frame → observations;
* :mod:`~supervisor.proximity.zones`: ``separation_distances`` (ISO/TS 15066 or explicit),
  ``speed_scale`` (the ramp the core applies) and ``zone_of``.
"""
