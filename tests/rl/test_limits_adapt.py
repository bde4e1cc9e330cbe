"""Stage 2 on a differential-drive base (vx in [-0.5, 1.0], no vy): the refiner's action
range, its checkpoint and its evaluation all keep to the robot's range."""

import dataclasses

import torch
import yaml

from cenav.eval.runner import evaluate
from cenav.models.checkpoint import build_expert, save_expert
from cenav.models.encoder import EncoderParams
from cenav.models.velflow import VelFlowParams
from cenav.rl.adapt import AdaptConfig, adapt
from cenav.rl.checkpoint import load_checkpoint
from cenav.rl.env import EnvParams
from cenav.rl.policy import load_refiner_policy
from cenav.rl.ppo import PPOConfig
from cenav.rl.refiner import RefinerParams

ENC = EncoderParams(channels=(4, 8, 8), hidden=32, embed_dim=32)
DIFF_DRIVE = {
    "name": "diffdrive", "radius": 0.3,
    "limits": {"vx": [-0.5, 1.0], "vy": 0, "vyaw": 1.0},
    # wheels: lag, latency and noise on the yaw rate; the lateral axis has noise modelled
    # too, which the plant must not turn into motion
    "controller": {"latency": 0.05, "time_constant": {"vx": 0.2, "vy": 0.2, "vyaw": 0.15},
                   "tracking_gain": {"vx": 0.95, "vy": 1.0, "vyaw": 0.9},
                   "noise_std": {"vx": 0.0, "vy": 0.1, "vyaw": 0.05}},
}


def test_a_refiner_trained_on_a_differential_drive_base_commands_only_what_it_can(tmp_path):
    profile = tmp_path / "diffdrive.yaml"
    profile.write_text(yaml.safe_dump(DIFF_DRIVE))
    flow = save_expert(tmp_path / "flow.pt",
                       build_expert("velflow", VelFlowParams(num_layers=2, hidden=32, encoder=ENC)))
    config = AdaptConfig(
        robot=str(profile), variant="cenav", expert=str(flow), iterations=2, num_envs=8,
        steps_per_iteration=4, validation_suite="", checkpoint_every=1, world_refresh_every=1,
        env=EnvParams(world_size=12.0, num_obstacles=15, num_worlds=2, goal_min_distance=4.0,
                      max_episode_steps=50, pairs_per_world=8),
        ppo=PPOConfig(num_epochs=1, num_minibatches=2),
        refiner=RefinerParams(encoder=ENC, actor_hidden=(32,), critic_hidden=(32,)),
    )
    res = adapt(config, tmp_path / "run")
    payload = load_checkpoint(res.checkpoint)
    assert tuple(payload["limits"]) == ((-0.5, 1.0), 0.0, 1.0)
    policy = load_refiner_policy(res.checkpoint)
    assert torch.equal(policy.model.limits, torch.tensor([[-0.5, 0.0, -1.0], [1.0, 0.0, 1.0]]))

    report = evaluate(policy, str(profile), "smoke", keep_trajectories=False)
    achieved = report.achieved_velocity
    assert achieved is not None
    assert achieved["vy"] == [0.0, 0.0]
    assert -0.5 <= achieved["vx"][0] <= achieved["vx"][1] <= 1.0
    assert achieved["vx"][1] > 0  # it moved
    assert report.to_json()["achieved_velocity"] == achieved
    dataclasses.asdict(report)  # the report (with the new field) stays a plain dataclass
