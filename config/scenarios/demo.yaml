# The built-in demo (`gesture-supervisor simulate config/scenarios/demo.yaml`; the daemon's
# `demo` command replays it on a virtual CAN bus): every gesture once. Operator reset, point,
# hold, drive, open palm e-stop, thumbs-up reset, peace (mapped to nothing), fist -> home.
# Inputs persist until a later step changes them.
rate_hz: 30
duration: 21.0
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
  - t: 4.5
    hand: {gesture: thumbs_up, confidence: 0.9}                  # held 2 s: reset, lands in idle
  - t: 7.0
    hand: {gesture: peace, confidence: 0.9}                      # mapped to none: nothing happens
  - t: 8.0
    hand: null
  - t: 8.5
    hand: {gesture: fist, confidence: 0.9}                       # fist held 1 s -> home
  - t: 10.0
    hand: null                                                   # home finishes on its own
