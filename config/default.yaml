# gesture-supervisor reference configuration.
#
# Every key the program knows is listed here with its default value; unknown keys are errors,
# every number has a range, and `gesture-supervisor check-config FILE` validates a file and
# names the file, line and YAML path of every problem. Units: metres, seconds, radians.

# --- gestures section: see supervisor/config/gestures.py ---
# The gesture map. One entry per recognised gesture (`unknown` is never mapped):
#   action          estop | stop | home | navigate | reset | none
#                   estop: latched emergency stop (hold_s must be <= 0.15 s)
#                   stop: controlled stop back to idle;  home: drive back to the start pose
#                   navigate: drive with the pointed direction's twist (only `pointing`)
#                   reset: request to clear a latched e-stop;  none: recognised, does nothing
#   hold_s          how long the gesture must be held at or above min_confidence to act
#   min_confidence  evidence below this confidence counts as no gesture
#
# Recognition policy (docs/recognition.md; enforced by supervisor/gestures/classifier.py
# and measured by `gesture-supervisor evaluate`): errors do not cost the same.
#   1. a missed stop is the worst: the stop hand (open_palm) is four extended fingers with the
#      thumb spread OR alongside (fingers together), palm or back, upright, tilted or hanging;
#      only a thumb folded across the palm (a "four") is not a stop;
#   2. false motion next: a hand read as pointing (navigate), fist (home) or thumbs up (reset)
#      that is none of them. These are narrow: a fist needs the thumb on the fingers (thumbs
#      down, pinch: no); thumbs up needs thumb and knuckles upright (sideways thumb: no);
#      pointing needs a straight index and middle and ring folded (only the pinky may be
#      half bent), so a half-bent index over the thumb (a "little bit" pinch) is not; an index
#      aimed at the lens has no direction; no motion gesture from a hand on a face
#      (shush, finger on the chin), found from the pose's face landmarks;
#   3. a false stop (another flat hand read as stop) is an annoyance, accepted at a modest rate.
# Keep open_palm bound to estop: a bystander's stop is honoured from any hand in view.
gestures:
  open_palm:
    action: estop
    hold_s: 0.0            # no hold: acts on the first consistent evidence (smoothing debounces)
    min_confidence: 0.6
  fist:
    action: home
    hold_s: 1.0
    min_confidence: 0.7
  pointing:
    action: navigate
    hold_s: 1.0
    min_confidence: 0.7
    # One entry per direction (image terms: N = up, E = image right); each is a body-frame
    # twist {linear: m/s forward, angular: rad/s counter-clockwise} or `disabled`.
    # Every direction must be listed. Twists must lie within control.max_*.
    directions:
      N: {linear: 0.3, angular: 0.0}
      NE: {linear: 0.2, angular: -0.4}
      E: {linear: 0.0, angular: -0.6}
      SE: disabled
      S: disabled           # no reversing: the camera does not see behind the robot
      SW: disabled
      W: {linear: 0.0, angular: 0.6}
      NW: {linear: 0.2, angular: 0.4}
  thumbs_up:
    action: reset
    hold_s: 2.0
    min_confidence: 0.8
  peace:
    action: none
    hold_s: 1.0
    min_confidence: 0.7

# --- control section: see supervisor/config/control.py ---
# Timing and limits of the decision core. Ordering checked at load: one control period
# <= hand_lost_timeout_s < max_duration_s, one control period <= evidence_stale_timeout_s.
# Safety bounds (config/safety_design.py): hand_lost_timeout_s and evidence_stale_timeout_s at
# most 1 s (the robot keeps moving that long with nobody commanding it: 0.5 m at 0.5 m/s).
control:
  rate_hz: 50.0                    # control ticks per second the core is stepped at
  hand_lost_timeout_s: 0.3         # executing stops when the commanding gesture is gone this long
  max_duration_s: 30.0             # executing stops after this long even if the gesture is held
  evidence_stale_timeout_s: 0.5    # evidence older than this (or none yet) -> e-stop stale_evidence
  max_linear_mps: 0.5              # no command is faster than this (m/s) ...
  max_angular_radps: 1.5           # ... or turns faster than this (rad/s)
  home:                            # return to the start pose (the first odometry seen)
    position_tolerance_m: 0.05     # reached within this distance of the start position
    heading_tolerance_rad: 0.1     # and within this angle of the start heading
    rotate_in_place_rad: 0.5       # larger bearing errors turn on the spot first
    linear_gain: 1.0               # m/s per metre still to go
    angular_gain: 2.0              # rad/s per radian of heading error
    max_linear_mps: 0.3            # <= control.max_linear_mps
    max_angular_radps: 0.8         # <= control.max_angular_radps
    timeout_s: 60.0                # homing longer than this stops (cause home_timeout)

# --- proximity section: see supervisor/config/proximity.py ---
# Speed and separation monitoring (ISO/TS 15066), measured from the camera to the nearest person
# (distance less 2 sigma beyond Zd, less the walk since the frame beyond the latency). iso_ts_15066:
# the allowed speed is the largest v whose Sp(v) fits that separation, so the base slows as a
# person nears; inside Sp(0) it may not move at all: a protective stop (person_in_protective_zone,
# latched). explicit: inside protective_distance_m stop; up to warning_distance_m the speed scale
# falls linearly to min_speed_scale. `check-config --show` prints the distances and the envelope
# (docs/safety-envelope.md).
proximity:
  mode: iso_ts_15066               # iso_ts_15066: protective distance from `separation` below;
                                   # explicit: protective_distance_m / warning_distance_m as given
  protective_distance_m: 1.2       # explicit mode only
  warning_distance_m: 2.5          # explicit mode only; must be greater than protective_distance_m
  warning_margin_m: 1.5            # iso_ts_15066 mode: warning = Sp(full speed) + this
  min_speed_scale: 0.2             # explicit mode: speed scale at the protective distance
  auto_clear_after_s: null         # seconds the zone must stay empty for the stop to clear by
                                   # itself (>= 1); null: it needs a reset like any other e-stop
  lost_in_zone_timeout_s: null     # a person lost from view inside the zone counts as there
                                   # until seen outside it, or (if set, >= 5) nobody seen this long
  # The separation terms hold in both modes: explicit distances must be at least the Sp they
  # give. Safety bounds (ISO 13855): human_speed_mps >= 1.6, intrusion_distance_m >= 0.85,
  # pipeline_latency_s >= 1/30 (one frame), bus_latency_s >= 0.001, deceleration <= 9.81 (1 g);
  # every pointing twist's outer wheel (|linear| + |angular| * track/2) within robot_max_speed_mps.
  separation:                      # ISO/TS 15066: Sp = Sh + Sr + Ss + C + Zd + Zr
    human_speed_mps: 1.6           # approaching person (ISO 13855 walking speed)
    pipeline_latency_s: 0.2        # capture -> evidence latency p99, hands or persons (bench --paced 30,
                                   # 1280x720, 2 cores: 0.114 s quiet, 0.138 s beside two CPU hogs,
                                   # plus margin); measure it on the robot: check-config --bench
    control_period_s: 0.02         # one control tick (1 / control.rate_hz)
    bus_latency_s: 0.005           # decision -> drives acting on the stop frame
    robot_max_speed_mps: 0.5       # fastest approach of the robot (largest navigate speed)
    robot_deceleration_mps2: 1.0   # guaranteed braking deceleration (quick stop); at most what the
                                   # drives really brake; SSM slows with min(this, stop ramp)
    intrusion_distance_m: 0.85     # C: reach beyond the measured position (ISO 13855 arm reach)
    human_uncertainty_m: 0.25      # Zd: person position uncertainty
    robot_uncertainty_m: 0.02      # Zr: robot position uncertainty
  camera:                          # pinhole model of the camera that sees people
    image_width_px: 1280           # image size the intrinsics refer to (rescaled for other sizes)
    image_height_px: 720
    focal_length_px: null          # give this or horizontal_fov_deg (the other null)
    horizontal_fov_deg: 60.0       # horizontal field of view, used when focal_length_px is null
    mounting_height_m: null        # camera height above the floor; enables the feet-on-floor cue
    pitch_deg: 0.0                 # downward tilt of the optical axis
  body:                            # adult body segment priors (joint centre to joint centre)
    shoulder_width_m: 0.35         # left to right shoulder joint
    hip_width_m: 0.24              # left to right hip joint
    torso_length_m: 0.50           # mid-shoulders to mid-hips
    upper_arm_m: 0.29              # shoulder to elbow
    forearm_m: 0.25                # elbow to wrist
    thigh_m: 0.42                  # hip to knee
    shank_m: 0.41                  # knee to ankle
    eye_distance_m: 0.063          # between the eye centres
    ear_distance_m: 0.15           # ear to ear
    ear_to_shoulder_m: 0.20        # ear to the shoulder joint of the same side
    scale_sigma: 0.07              # relative spread of body size between adults (shared by all cues)
  estimator:                       # how landmarks become a distance (supervisor/proximity/distance.py)
    min_landmark_score: 0.5        # a landmark counts when min(visibility, presence) reaches this
    pixel_noise_px: 2.0            # landmark position noise, one sigma
    min_foreshortening: 0.35       # segments seen shorter than this fraction are not used
  tracking:                        # per-person Kalman tracking of the distance
    process_accel_mps2: 2.0        # random acceleration of a person (process noise)
    max_coast_s: 0.5               # a person not seen this long is dropped; until then it coasts
    gate_sigma: 4.0                # farther than this many sigmas: outlier (nearer: believed at once)
    max_image_jump: 0.5            # largest move between frames, in bounding-box heights, of one person

# --- perception section: see supervisor/config/perception.py ---
perception:
  source: "camera:0"               # camera:INDEX | video:PATH | images:DIR | stream:URL | gst:PIPELINE
  mirror: false                    # flip frames horizontally (selfie-style camera)
  camera_timeout_s: 0.5            # no frame for this long -> camera_stall (a stop)
  frame_rate_hz: 30                # the camera's rate: the envelope runs the evidence filter at it
  models:                          # env GESTURE_SUPERVISOR_HAND_MODEL / _POSE_MODEL override the paths
    hand_model_path: null          # local hand_landmarker.task; null: verified copy in cache_dir
    hand_model_sha256: null        # if set, the local hand model must have this SHA-256
    pose_variant: lite             # lite | full: official pose bundle used from the cache
    pose_model_path: null          # local pose landmarker .task; null: verified copy in cache_dir
    pose_model_sha256: null        # if set, the local pose model must have this SHA-256
    cache_dir: null                # `models fetch` target; null: ~/.cache/gesture-supervisor/models
  hands:                           # MediaPipe HandLandmarker
    min_detection_confidence: 0.5
    min_presence_confidence: 0.5
    min_tracking_confidence: 0.5
    num_hands: 2                   # 1..2
    second_look: true              # pose shows more wrists than hands found: look again in a
                                   #   crop around each such wrist, turned forearm-up (needs pose)
    zoom_out: true                 # no look found a hand: look again at the frame padded by a
                                   #   quarter of its size (a hand filling or cut by the frame)
    close_up: true                 # zoomed out still none: the landmark model on the whole frame,
                                   #   then on windows of it, without the palm detector
    far: true                      # still none: the hand landmarker on tiles of the frame, half
                                   #   its shorter side (a far operator's small hand)
    reread: true                   # a still's hand read as no gesture: read again on its tracking
                                   #   crop and that crop mirrored; both agreeing decide (a
                                   #   stream reads the tracking crop on the next frame anyway)
  pose:                            # MediaPipe PoseLandmarker (person distance)
    min_detection_confidence: 0.5
    min_presence_confidence: 0.5
    min_tracking_confidence: 0.5
    enabled: true                  # false: no person distances (nobody is ever seen!)
    num_poses: 4                   # every person counts, not only the operator
    input_width_px: 640            # wider frames are shrunk to this for the pose model (area
                                   # averaging): as many people found, for less time; null: as is
    concurrent: true               # pose on its own thread, alongside the hands (docs/performance.md)
    max_wait_s: 0.0                # wait this long after the hands for the same frame's pose, else
                                   # use the newest finished one; its persons carry that frame's age
                                   # (0: the models work on consecutive frames at once)
  landmark_filter:                 # constant-velocity Kalman filter per hand landmark
    image_accel_std: 4.0           # process noise, image widths / s^2 (a waving hand: ~4)
    image_measurement_std: 0.006   # image widths
    world_accel_std: 2.0           # m / s^2
    world_measurement_std: 0.004   # m
    gate_mahalanobis: 5.0          # farther than this many sigmas from the prediction: outlier
    max_outlier_fraction: 0.25     # more outliers at once: the hand moved or changed shape, restart
    max_consecutive_outliers: 2    # then the filter restarts from the measurement
  evidence_filter:                 # Kalman filter over gesture class probabilities
    process_std: 0.6               # per sqrt(s); with measurement_std sets the response time
    measurement_std: 0.25
    enter_threshold: 0.6           # a gesture is reported once its probability reaches this ...
    exit_threshold: 0.4            # ... and kept until it falls below this
    min_consistent_frames: 2       # and only if the classifier said it this many frames in a row
  tracking:
    max_match_distance: 0.2        # image widths a hand may move between frames and keep its id
    dropout_s: 0.3                 # unseen this long: the track ends, its filters restart
    operator_rule: largest         # the largest hand is the operator; kept while executing
  degrade:                         # perception behind the camera sheds work, in this order: far look,
                                   #   close-up, zoom-out, second look, then pose every 2nd, 3rd ...
                                   #   frame down to the floor (supervisor/perception/degrade.py)
    enabled: true                  # false: never shed; a CPU too slow for the camera ends in stale_evidence
    window_s: 1.0                  # judged behind or not per window of this long
    behind_drop_fraction: 0.1      # more of the camera's frames dropped in a window: behind
    behind_latency_s: null         # capture->evidence p90 above this: behind; null: pipeline_latency_s
    restore_after_s: 3.0           # this long not behind: one level back (doubled after a bounce)
    pose_floor_hz: 8.0             # the pose rate is never lowered below this

# --- can section: see supervisor/config/can.py ---
can:
  interface: socketcan             # python-can interface: socketcan on the robot, virtual in-process
  channel: vcan0                   # can0 on the robot; vcan0 for the HIL tests
  bitrate: 500000                  # bit/s, for interfaces that set it (SocketCAN: `ip link` sets it)
  left_node_id: 1                  # CANopen node ids of the CiA 402 wheel drives
  right_node_id: 2
  left_drive:                      # boot configuration by SDO before the loop starts (every write read back)
    eds: null                      # the drive's EDS; null: config/cia402_drive.eds (the simulated drive)
    vendor_id: 0x00000000          # expected 0x1018:01 / :02; another drive is refused (drive_config)
    product_code: 0x00000402
    producer_heartbeat_ms: 100     # 0x1017: the drive's heartbeat
    consumer_heartbeat_ms: 250     # 0x1016: the drive quick-stops (0x6007) this long after our NMT heartbeat stops; 0: none
    rpdo_deadline_ms: 0            # 0x1400:05: receive deadline, only if the firmware monitors it; 0: none
    tpdo_event_timer_ms: 20        # 0x1800:05 / 0x1801:05: status TPDOs at least this often
    external_stop_chain: false     # true: a hardware stop chain stops this drive when we die (required if no dead-man)
  right_drive:                     # same fields as left_drive (a YAML anchor &drive / *drive works too)
    eds: null
    vendor_id: 0x00000000
    product_code: 0x00000402
    producer_heartbeat_ms: 100
    consumer_heartbeat_ms: 250
    rpdo_deadline_ms: 0
    tpdo_event_timer_ms: 20
    external_stop_chain: false
  supervisor_node_id: 127          # our NMT heartbeat is 0x700 + this (what the drives' 0x1016 watches)
  nmt_heartbeat_period_s: 0.05     # NMT heartbeat period (operational)
  sdo_timeout_s: 1.0               # boot configuration: no SDO answer this long refuses the drive
  boot_time_limit_s: 10.0          # one drive's whole boot configuration, once it answers
  boot_retries: 3                  # device type probes of a silent drive, then it waits for its boot-up
  boot_retry_interval_s: 1.0
  limits:                          # acceleration limiter between the core and the drives (and their ramps)
    max_linear_acceleration_mps2: 0.5     # speeding up (0x6083 with the angular term)
    max_angular_acceleration_radps2: 2.0
    stop_deceleration_mps2: 0.5           # controlled stop (STOP, leaving a motion): 0x6084
    quick_stop_deceleration_mps2: 1.5     # quick stop (ESTOP, faults): 0x6085; >= proximity robot_deceleration_mps2
  estop_frame_id: 0x010            # supervisor frames (config/supervisor.dbc); 11-bit, unique,
  heartbeat_frame_id: 0x110        #   clear of the drives' CANopen COB-IDs
  reset_panel_frame_id: 0x120      # ResetRequest accepted only from this id
  reset_release_timeout_s: 0.5     # no pressed ResetRequest this long = button released
  # Safety bounds (config/safety_design.py): the heartbeat period at most half the drives' 0.2 s
  # watchdog; drive_heartbeat/feedback timeouts at most 1 s and quick_stop_confirm at most 0.5 s
  # (longer and a silent or disobeying drive goes unnoticed); standstill at most 0.01 m/s at the
  # wheel; the fastest wheel speed must fit the drives' int32 target velocity.
  supervisor_heartbeat_period_s: 0.05  # SupervisorHeartbeat period (drives stop after 200 ms without)
  estop_repeat_period_s: 0.1       # EStop frame repeated at this period while latched
  drive_heartbeat_timeout_s: 0.35  # drive heartbeat older than this: drive_heartbeat_lost
  drive_feedback_timeout_s: 0.2    # statusword older than this: drive_heartbeat_lost; a stop ends after this long unpowered
  quick_stop_confirm_timeout_s: 0.1  # statusword must leave "operation enabled" this fast: else drive_fault
  stop_timeout_s: 2.0              # quick-stopped drive at standstill and disabled within this: else drive_fault
  enable_timeout_s: 0.5            # power-up (shutdown, switch on, enable) within this: else drive_fault
  fault_reset_retry_s: 1.0         # while latched, a drive fault standing this long gets a fault reset (then at most this often)
  nmt_start_retry_s: 0.5           # NMT start to a non-operational drive at most this often
  standstill_counts_per_s: 50      # |velocity actual| at or below this is standstill (counts/s)
  wheel_radius_m: 0.08             # base geometry: differential drive
  track_width_m: 0.40
  gear_ratio: 10.0                 # motor turns per wheel turn
  counts_per_turn: 4096            # encoder counts per motor turn (units of 0x6064, 0x606C, 0x60FF)
  right_inverted: false            # true: right motor mounted mirrored
  bus_log: null                    # record all bus traffic to this file; null: off
  bus_log_format: candump          # candump (.log) | asc

# --- daemon section: see supervisor/config/daemon.py ---
# How `gesture-supervisor run` behaves as a service. Nothing here changes what the robot does,
# except journal.stop_on_journal_failure.
daemon:
  socket:                          # local control socket for `status`, `reset`, `reload`
    path: null                     # null: $RUNTIME_DIRECTORY/control.sock under systemd,
                                   #   /run/gesture-supervisor/control.sock as root,
                                   #   else $XDG_RUNTIME_DIR/gesture-supervisor/control.sock
    mode: "0660"                   # owner + group only (quote it: YAML reads 0660 as decimal)
    group: null                    # group allowed to use it (e.g. gesture-operators); null: owner only
  metrics:                         # Prometheus endpoint, read-only
    enabled: true
    address: 127.0.0.1             # loopback; anything else needs allow_non_loopback: true
    port: 9109                     # 0 picks a free port (shown by `status`)
    allow_non_loopback: false
  journal:                         # append-only event journal (JSON lines)
    enabled: true
    dir: null                      # null: $STATE_DIRECTORY/journal under systemd,
                                   #   /var/lib/gesture-supervisor/journal as root,
                                   #   else ~/.local/state/gesture-supervisor/journal
    max_bytes: 8388608             # rotate journal.jsonl beyond 8 MiB
    rotate_count: 5                # keep journal.jsonl.1 ... .5
    flush_interval_s: 1.0          # fsync at most this often: a power cut loses at most this
    queue_size: 10000              # records buffered for the writer; overflow is counted as lost
    stop_on_journal_failure: false # true: an unwritable journal stops the daemon (exit 1); false: report, run on
  watchdog:
    enabled: true                  # WATCHDOG=1 from the control tick when the unit sets WatchdogSec
    ping_fraction: 0.5             # ping every half watchdog interval
  log:
    level: info                    # debug | info | warning | error
    format: text                   # text | json (one line per event either way)
  status_interval_s: 0.2           # refresh of the status snapshot served on the socket

# --- ros2 section: see supervisor/config/ros2.py ---
# ROS 2 over DDS (optional extra: pip install -e '.[ros2]'; docs/ros2.md). Off: nothing
# DDS is loaded. On: gesture_commands, state, persons, diagnostics published under the namespace,
# and one input, <namespace>/estop (std_msgs/Bool true latches remote_estop). A DDS failure is
# logged and counted; it never stops or starts the robot. Changing it needs a restart.
ros2:
  enabled: false
  domain_id: 0                     # ROS_DOMAIN_ID of the ROS 2 machines (0..232)
  namespace: /                     # this robot's namespace, e.g. /robot1 (valid ROS 2 name, absolute)
  interface: null                  # network interface for DDS (e.g. eth0; lo keeps it on the machine)
  multicast: true                  # false: discovery by unicast to `peers` only
  peers: []                        # discovery peers (addresses or host names) when multicast is off

# --- recorder section: see supervisor/config/recorder.py ---
# The incident recorder (docs/recording.md): the last buffer_s seconds of camera frames (small
# JPEGs), hand and pose landmarks, gesture evidence, core inputs, state, commands, persons and
# every CAN frame in memory; on each e-stop, fault and operator reset (and `gesture-supervisor
# record`) they and the after_s seconds after become one MCAP file (Foxglove, the mcap tools).
# A writer thread writes; a full disk loses recordings (counted), never the robot.
recorder:
  enabled: true
  dir: null                        # null: $STATE_DIRECTORY/incidents, /var/lib/gesture-supervisor/
                                   #   incidents as root, else ~/.local/state/gesture-supervisor/incidents
  buffer_s: 10.0                   # seconds before the incident (1..120)
  after_s: 2.0                     # seconds after it (0..30)
  frame_rate_hz: 5.0               # camera frames kept per second (0..30; 0: no frames)
  frame_width_px: 320              # frames shrunk to this width (64..1920)
  jpeg_quality: 70                 # 10..95
  max_buffer_mb: 64.0              # memory the ring buffer may hold (1..2048)
  max_recordings: 50               # files kept; the oldest go first (1..100000)
  max_age_days: 30.0               # files older than this are removed (0.01..3650)
  max_total_mb: 500.0              # disk all recordings may take (1..1000000)

# --- live_view section: see supervisor/config/live_view.py ---
# The recorder's channels live over the Foxglove WebSocket protocol (Foxglove: open connection,
# ws://127.0.0.1:8765). Off by default; loopback by default; another address needs a token.
live_view:
  enabled: false
  address: 127.0.0.1               # IP address to bind; non-loopback only with a token
  port: 8765                       # 0..65535; 0 picks a free one
  token: null                      # 16+ characters; clients connect to ws://host:port/?token=...
  frame_rate_hz: 10.0              # camera frames sent per second (0..30)

# --- acknowledge section: see supervisor/config/acknowledge.py ---
# Settings against the safety design are refused unless acknowledged here, with the reason it is
# safe on this robot; check-config prints each acknowledgement in force.
acknowledge:
  no_person_detection: null        # required with perception.pose.enabled: false: what detects
                                   #   people instead (e.g. a safety laser scanner on the STO)
  long_watchdogs: null             # permits watchdog timeouts beyond 1 s (quick-stop confirm
                                   #   0.5 s): a slow test rig only, never a robot
