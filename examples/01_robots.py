"""01 · Robots as plants: the five built-in controllers and their tracking error (Table 6).

Run: .venv/bin/python examples/01_robots.py   (a few seconds)
"""

import torch

from cenav.embodiments import builtin_profiles, make_plant, tracking_error

for name, profile in builtin_profiles().items():
    result = tracking_error(profile, num_trials=128, seed=0)
    print(f"{name:12s} limits={profile.limits} radius={profile.radius} m "
          f"tracking error {result.error_m:.2f} m (paper {result.paper_m} m)")

# A plant turns commands into achieved body motion: step Go2 with 1 m/s forward for 1 s.
plant = make_plant("go2", num_envs=2, seed=0)
for _ in range(10):
    out = plant.step(torch.tensor([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]), dt=0.1)
print("go2 achieved velocity after 1 s:", out.velocity.round(decimals=2).tolist(), "tilt [rad]:", out.tilt.round(decimals=3).tolist())
