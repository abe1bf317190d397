"""gesture-supervisor: a safety-supervised gesture controller for a robot base.

Data flow (one tick): ``perception`` (edge) → ``smoothing`` → ``gestures`` / ``proximity`` →
``core`` (pure decision: failsafe rules + state machine) → ``actuation`` (edge: CANopen drives).
``runtime`` runs the loop and the daemon around it; ``config`` validates YAML; ``cli`` is the
command line.
"""

__version__ = "0.1.0"
