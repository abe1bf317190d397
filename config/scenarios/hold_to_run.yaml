# Hold-to-run: a short dropout is bridged, a longer one stops; a gesture held too long stops at
# max_duration and does not restart until it is released and shown again.
rate_hz: 30
duration: 14.0
config:
  control: {max_duration_s: 4.0}
steps:
  - t: 0.0
    reset: true
  - t: 0.5
    hand: {gesture: pointing, direction: N}      # executing from 1.5
  - t: 2.5
    hand: null                                   # 0.2 s dropout: bridged (hand_lost_timeout 0.3 s)
  - t: 2.7
    hand: {gesture: pointing, direction: N}
  - t: 4.0
    hand: {gesture: pointing, direction: E, confidence: 0.4}   # too unsure: counts as lost
  - t: 4.5
    hand: {gesture: pointing, direction: E}      # shown again: a new confirmation, executing at 5.5
  # held on: max_duration (4 s) stops it at 9.5, and the still-held gesture does not restart it
  - t: 11.0
    hand: null                                   # released ...
  - t: 11.5
    hand: {gesture: pointing, direction: W}      # ... and shown again: confirming, executing at 12.5
