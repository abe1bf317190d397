# The built-in demo (`gesture-supervisor simulate config/scenarios/demo.yaml`; the daemon's
# `demo` command replays it on a virtual CAN bus): reset, point, hold, drive, open palm e-stop,
# reset, fist -> home. Inputs persist until a later step changes them.
rate_hz: 30
duration: 22.0
steps:
  - t: 0.0
    reset: true                                                  # boots latched (startup): reset
  - t: 0.5
    hand: {gesture: pointing, direction: N, confidence: 0.95}    # point forward: confirming
  # held 1 s -> executing at 1.5: drive forward
  - t: 2.5
    hand: {gesture: pointing, direction: NW, confidence: 0.93}   # same gesture, new direction
  - t: 3.5
    hand: {gesture: open_palm, confidence: 0.9}                  # open palm: latched e-stop
  - t: 4.0
    hand: null
  - t: 5.0
    reset: true                                                  # reset lands in idle, no motion
  - t: 6.0
    hand: {gesture: fist, confidence: 0.9}                       # fist held 1 s -> home
  - t: 7.5
    hand: null                                                   # home finishes on its own
