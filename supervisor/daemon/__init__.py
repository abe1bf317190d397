"""The daemon's services around the control loop: control socket, metrics, journal, reload, sd_notify.

:class:`~supervisor.daemon.services.DaemonServices` attaches them to a
:class:`~supervisor.runtime.control_loop.ControlLoop` as one loop observer; each service's per-tick
duty fails alone (:mod:`supervisor.daemon.service_health`). The loop itself, its evidence sources
and the ROS 2 bridge are :mod:`supervisor.runtime`, one layer below.
"""
