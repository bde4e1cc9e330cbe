"""00 · Worlds and scans: build obstacle forests, cast the 144-ray LiDAR, check collisions.

Run: .venv/bin/python examples/00_world.py   (a few seconds)
"""

import torch

from cenav.world.forest import obstacle_forest
from cenav.world.sampling import sample_start_goal

# Four 20 m forests with 300 boxes each (the paper's N_o = 300 evaluation density).
world = obstacle_forest(num_worlds=4, size=20.0, num_obstacles=300, seed=0)
world_idx = torch.arange(8) % 4  # two envs per world
start, goal = sample_start_goal(world, world_idx, radius=0.2, min_distance=10.0,
                                generator=torch.Generator().manual_seed(0))
yaw = torch.atan2(goal[:, 1] - start[:, 1], goal[:, 0] - start[:, 0])
scan = world.scan(start, yaw, world_idx)  # (8, 144) [m], exact ray-box hits, clipped at 4 m
print("scan shape", tuple(scan.shape), "nearest obstacle per env [m]:", scan.min(1).values.round(decimals=2).tolist())
print("start-goal distance [m]:", (goal - start).norm(dim=1).round(decimals=1).tolist())
print("any start in collision for a 0.2 m disc:", bool(world.collides(start, 0.2, world_idx).any()))
