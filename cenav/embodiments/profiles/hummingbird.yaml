# AscTec Hummingbird quadrotor, controller: OmniDrones position/velocity controller (paper
# app:controllers), flown at fixed altitude (2.5D, paper §4.1).
name: hummingbird
# Footprint: AscTec Hummingbird 0.54 m tip-to-tip rotor span (AscTec Hummingbird datasheet);
# radius = half span.
radius: 0.27  # [m]
# The airframe flies up to ~15 m/s (AscTec datasheet); navigation uses the expert's limits
# (Table tab:dwa_params: 1.5 m/s, 1.57 rad/s), holonomic in x and y.
limits: {vx: 1.5, vy: 1.5, vyaw: 1.57}
controller:
  latency: 0.02                 # [s] assumption
  time_constant: {vx: 0.15, vy: 0.15, vyaw: 0.10}   # [s] assumption, calibrated
  accel_limit: {vx: 4.0, vy: 4.0, vyaw: 6.0}         # [m/s^2, rad/s^2] assumption
  tracking_gain: {vx: 1.0, vy: 1.0, vyaw: 1.0}       # [-]
  sway_amplitude: {vx: 0.0, vy: 0.0, vyaw: 0.0}      # no gait
  gait_frequency: 0.0           # [Hz]
  noise_std: {vx: 0.040, vy: 0.040, vyaw: 0.040}        # [m/s, rad/s] calibrated
  noise_correlation_time: 0.5   # [s]
  tilt_per_accel: {roll: 0.10, pitch: 0.10}          # [rad/(m/s^2)] ~ atan(a / g) / a
  sway_tilt: {roll: 0.0, pitch: 0.0}                 # [rad]
  roll_threshold: 0.35          # [rad] assumption
  pitch_threshold: 0.35         # [rad] assumption
source: >-
  Size: AscTec Hummingbird datasheet. Limits: the expert's (Table tab:dwa_params).
  Controller model: assumptions calibrated so that the tracking-error protocol gives
  Table tab:controller_details (0.20 m).
