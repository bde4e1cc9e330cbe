# MagicDog quadruped, controller: proprietary manufacturer checkpoint (paper app:controllers).
name: magicdog
# No public specification was available to us: size and limits are assumptions for a
# Go2-class quadruped (body ~0.65 m x 0.30 m); collision radius as for go2: half width
# 0.15 m + 0.1 m = 0.25 m.
radius: 0.25  # [m] assumption
limits: {vx: 1.2, vy: 0.6, vyaw: 1.2}   # [m/s, m/s, rad/s] assumption
controller:
  latency: 0.04                 # [s] assumption
  time_constant: {vx: 0.20, vy: 0.20, vyaw: 0.15}   # [s] assumption, calibrated
  accel_limit: {vx: 3.0, vy: 2.0, vyaw: 5.0}         # [m/s^2, rad/s^2] assumption
  tracking_gain: {vx: 0.97, vy: 0.95, vyaw: 0.95}    # [-] assumption, calibrated
  sway_amplitude: {vx: 0.03, vy: 0.05, vyaw: 0.08}   # [m/s, rad/s] assumption
  gait_frequency: 2.2           # [Hz] assumption
  noise_std: {vx: 0.067, vy: 0.067, vyaw: 0.067}        # [m/s, rad/s] calibrated
  noise_correlation_time: 1.0   # [s]
  tilt_per_accel: {roll: 0.03, pitch: 0.03}          # [rad/(m/s^2)] assumption
  sway_tilt: {roll: 0.02, pitch: 0.015}              # [rad] assumption
  roll_threshold: 0.25          # [rad] assumption
  pitch_threshold: 0.25         # [rad] assumption
source: >-
  No public specification available: size, limits and controller model are assumptions
  (a Go2-class quadruped) calibrated so that the tracking-error protocol gives Table
  tab:controller_details (0.28 m).
