# Unitree H1 biped, controller: Isaac Lab pre-trained H1 locomotion policy (paper
# app:controllers). That policy was trained with commands lin_vel_x in [0, 1] m/s,
# lin_vel_y = 0 and ang_vel_z in [-1, 1] rad/s (Isaac Lab H1RoughEnvCfg), so lateral and
# backward commands are tracked poorly: modelled by a low lateral tracking gain.
name: h1-nonoise
# Footprint: H1 shoulder width ~0.5 m with arm swing (Unitree H1 specifications, height
# 1.8 m); collision radius 0.25 m = half the shoulder width (assumption; arms swing in
# the walking direction).
radius: 0.25  # [m]
# Unitree quotes a moving speed of 1.5 m/s (up to 3.3 m/s record); the policy's command
# range is vx <= 1.0 m/s, |vyaw| <= 1.0 rad/s. vy = 0.3 m/s is an assumption.
limits: {vx: 1.0, vy: 0.3, vyaw: 1.0}
controller:
  latency: 0.15                 # [s] assumption
  time_constant: {vx: 0.80, vy: 1.00, vyaw: 0.60}   # [s] assumption, calibrated
  accel_limit: {vx: 0.8, vy: 0.4, vyaw: 1.0}         # [m/s^2, rad/s^2] assumption
  tracking_gain: {vx: 0.70, vy: 0.20, vyaw: 0.60}    # [-] lateral untrained (see above)
  sway_amplitude: {vx: 0.05, vy: 0.15, vyaw: 0.20}   # [m/s, rad/s] bipedal sway (assumption)
  gait_frequency: 0.9           # [Hz] stride frequency (~1.8 steps/s, assumption)
  noise_std: {vx: 0.0, vy: 0.0, vyaw: 0.0}        # [m/s, rad/s] set to 0 for the noise check (results/dwa_robots/noise_check.json)
  noise_correlation_time: 2.0   # [s]
  tilt_per_accel: {roll: 0.04, pitch: 0.04}          # [rad/(m/s^2)] assumption
  sway_tilt: {roll: 0.05, pitch: 0.03}               # [rad] assumption
  roll_threshold: 0.25          # [rad] assumption
  pitch_threshold: 0.25         # [rad] assumption
source: >-
  Size and speed: Unitree H1 specifications (unitree.com/h1). Command ranges: Isaac Lab
  H1RoughEnvCfg. Controller model: assumptions calibrated so that the tracking-error
  protocol gives Table tab:controller_details (1.56 m).
