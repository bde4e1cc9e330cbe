# Boston Dynamics Spot quadruped, controller: open-source RL checkpoint
# (huggingface.co/Kyu3224/quadruped-locomotion-policy, paper app:controllers).
name: spot-nonoise
# Footprint: Spot 1.10 m x 0.50 m (Boston Dynamics Spot specifications, "Length 1100 mm,
# Width 500 mm"). Collision radius (ours, as for go2): half width 0.25 m + 0.05 m = 0.30 m.
radius: 0.30  # [m]
# Max speed 1.6 m/s (Boston Dynamics Spot specifications). Lateral and yaw limits are
# assumptions (half the forward speed; 1.0 rad/s).
limits: {vx: 1.6, vy: 0.8, vyaw: 1.0}
controller:
  latency: 0.10                 # [s] assumption
  time_constant: {vx: 0.60, vy: 0.60, vyaw: 0.50}   # [s] assumption, calibrated
  accel_limit: {vx: 1.5, vy: 1.0, vyaw: 2.0}         # [m/s^2, rad/s^2] assumption
  tracking_gain: {vx: 0.80, vy: 0.75, vyaw: 0.75}    # [-] assumption, calibrated
  sway_amplitude: {vx: 0.05, vy: 0.10, vyaw: 0.10}   # [m/s, rad/s] assumption
  gait_frequency: 1.6           # [Hz] assumption
  noise_std: {vx: 0.0, vy: 0.0, vyaw: 0.0}        # [m/s, rad/s] set to 0 for the noise check (results/dwa_robots/noise_check.json)
  noise_correlation_time: 1.0   # [s]
  tilt_per_accel: {roll: 0.03, pitch: 0.03}          # [rad/(m/s^2)] assumption
  sway_tilt: {roll: 0.03, pitch: 0.02}               # [rad] assumption
  roll_threshold: 0.25          # [rad] assumption
  pitch_threshold: 0.25         # [rad] assumption
source: >-
  Max speed and size: Boston Dynamics Spot specifications (bostondynamics.com/products/spot).
  Lateral/yaw limits and the controller model are assumptions calibrated so that the
  tracking-error protocol gives Table tab:controller_details (0.97 m).
