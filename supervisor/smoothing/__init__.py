"""Pure smoothing: Kalman filters over landmarks and gesture evidence, track identity.

No clock reads, no I/O: every time is a capture time passed in by the caller.
"""
