# A person walks towards the robot while it navigates: the speed scale falls through the warning
# zone, the protective zone stops it (latched), and leaving the zone does not restart motion.
# Zones are pinned here (explicit 1.2 m / 2.5 m) so the timeline does not depend on the ISO terms;
# explicit zones must still cover the ISO/TS 15066 distance, so the separation terms describe a
# low-latency, hard-braking robot (Sp 1.17 m).
rate_hz: 30
duration: 10.0
config:
  proximity:
    mode: explicit
    protective_distance_m: 1.2
    warning_distance_m: 2.5
    min_speed_scale: 0.2
    separation: {pipeline_latency_s: 0.05, robot_deceleration_mps2: 8.0, human_uncertainty_m: 0.05,
                 robot_uncertainty_m: 0.0}
  can: {limits: {quick_stop_deceleration_mps2: 8.0}}   # the drives brake that hard too
steps:
  - t: 0.0
    reset: true
    person: {distance_m: 6.0}                                    # far away: speed scale 1
  - t: 0.5
    hand: {gesture: pointing, direction: N, confidence: 0.95}    # executing from 1.5
  - t: 2.5
    person: {distance_m: 2.2}                                    # warning zone: slower
  - t: 3.0
    person: {distance_m: 1.6}                                    # closer: slower still
  - t: 3.5
    person: {distance_m: 1.0}                                    # protective zone: stop
  - t: 4.0
    person: null                                                 # lost from view inside: still stopped
  - t: 5.0
    person: {distance_m: 4.0}                                    # seen outside: zone clear, latch stays
  - t: 6.0
    reset: true                                                  # reset: idle, no motion
  - t: 8.0
    hand: null                                                   # the old hold never restarts motion
