# Faults while driving: each one e-stops within the tick, a reset is refused while the fault is
# active and accepted once it has cleared; a stalled camera (no frames) is stale evidence.
rate_hz: 30
duration: 14.0
steps:
  - t: 0.0
    reset: true
  - t: 0.5
    hand: {gesture: pointing, direction: E, confidence: 0.95}    # executing from 1.5
  - t: 2.0
    fault: camera_stall                                          # e-stop, cause camera_stall
  - t: 2.5
    reset: true                                                  # refused: fault still active
  - t: 3.0
    fault: null
    hand: null
  - t: 3.5
    reset: true                                                  # accepted: idle
  - t: 4.0
    fault: [drive_heartbeat_lost, drive_fault]                   # two faults: both latched
  - t: 5.0
    fault: null
  - t: 5.5
    reset: true
  - t: 6.0
    fault: bus_error
  - t: 6.5
    fault: null
  - t: 7.0
    reset: true
  - t: 7.5
    fault: perception_error
  - t: 8.0
    fault: null
  - t: 8.5
    reset: true
  - t: 9.0
    frames: false                                                # camera silent: stale evidence
  - t: 10.0
    frames: true
  - t: 11.0
    reset: true                                                  # fresh again: reset accepted
