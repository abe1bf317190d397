"""Human proximity from pose (pure): metric distance per person and tracking.

Modules:

* :mod:`~supervisor.proximity.landmarks`: ``PoseLandmarks``, the pose value the perception edge
  builds from MediaPipe's result;
* :mod:`~supervisor.proximity.camera`: ``CameraGeometry`` (pinhole, optional mounting);
* :mod:`~supervisor.proximity.distance`: ``estimate_person_distance`` → ``DistanceEstimate``;
* :mod:`~supervisor.proximity.tracker`: ``DistanceTracker``, one Kalman filter per person;
* :mod:`~supervisor.proximity.people`: ``observe_people``, poses of a frame → observations;

What a distance *means* (protective and warning zones, ISO/TS 15066) is safety policy and lives
in the core: :mod:`supervisor.core.zones`.
"""
