# Unitree Go2 quadruped, controller: in-house RL policy trained in Isaac Lab (paper app:controllers).
name: go2
# Footprint: Go2 body 0.70 m x 0.31 m standing (Unitree Go2 product page / user manual,
# "Dimensions (standing) 0.70 x 0.31 x 0.40 m"). Collision radius (ours, docs/DESIGN.md §3): half the
# body width (0.155 m) plus 0.1 m for gait sway and leg swing = 0.25 m; a circle around the
# whole 0.70 m length (0.38 m) would close every gap of the dense paper levels, where the
# paper's Go2 still succeeds 76 % of the time (Table tab:ablation_results, N_o = 700).
radius: 0.25  # [m]
# Go2 reaches ~3.5-3.7 m/s (Unitree spec, "max running speed"); navigation uses a practical
# limit equal to the expert's (Table tab:dwa_params: 1.5 m/s, 1.57 rad/s), lateral 1.0 m/s
# (Isaac Lab velocity task samples |vy| <= 1.0 m/s).
limits: {vx: 1.5, vy: 1.0, vyaw: 1.57}
controller:
  latency: 0.06                 # [s] 50 Hz policy + DDS transport (assumption)
  time_constant: {vx: 0.30, vy: 0.30, vyaw: 0.25}   # [s] assumption, calibrated
  accel_limit: {vx: 2.5, vy: 2.0, vyaw: 5.0}         # [m/s^2, rad/s^2] assumption
  tracking_gain: {vx: 0.95, vy: 0.90, vyaw: 0.90}    # [-] assumption, calibrated
  sway_amplitude: {vx: 0.05, vy: 0.08, vyaw: 0.15}   # [m/s, rad/s] trot sway (assumption)
  gait_frequency: 2.0           # [Hz] trot stride frequency (assumption)
  noise_std: {vx: 0.100, vy: 0.100, vyaw: 0.125}        # [m/s, rad/s] calibrated
  noise_correlation_time: 1.0   # [s]
  tilt_per_accel: {roll: 0.03, pitch: 0.03}          # [rad/(m/s^2)] assumption
  sway_tilt: {roll: 0.03, pitch: 0.02}               # [rad] assumption
  roll_threshold: 0.25          # [rad] assumption (paper gives no value)
  pitch_threshold: 0.25         # [rad] assumption
source: >-
  Limits and size: Unitree Go2 specifications (unitree.com/go2). Controller model:
  assumptions calibrated so that the tracking-error protocol gives Table
  tab:controller_details (0.52 m).
