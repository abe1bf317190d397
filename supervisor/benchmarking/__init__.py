"""Measuring tools: the perception path and the daemon's loop measured side by side (``bench``).

Above the runtime, which they measure (``bench``'s ``loop`` row runs the control loop and the camera
source on a virtual CAN bus), below the commands that print their results. Not part of the daemon.
"""
