"""Stage-2 runner: budgets, checkpoint/resume, cancellation and user errors."""

import dataclasses

import pytest
import torch

from cenav.errors import ConfigError
from cenav.models.checkpoint import build_expert, save_expert
from cenav.models.encoder import EncoderParams
from cenav.models.regression import RegressionParams
from cenav.models.velflow import VelFlowParams
from cenav.reporting import Cancelled, NullReporter
from cenav.rl.adapt import AdaptConfig, adapt
from cenav.rl.checkpoint import load_checkpoint
from cenav.rl.env import EnvParams
from cenav.rl.policy import load_refiner_policy
from cenav.rl.ppo import PPOConfig
from cenav.rl.refiner import RefinerParams

ENC = EncoderParams(channels=(4, 8, 8), hidden=32, embed_dim=32)
TINY = AdaptConfig(
    robot="go2", variant="pure-rl", iterations=2, num_envs=8, steps_per_iteration=4,
    validation_suite="", checkpoint_every=1, world_refresh_every=1,
    env=EnvParams(world_size=12.0, num_obstacles=15, num_worlds=2, goal_min_distance=4.0,
                  max_episode_steps=50, pairs_per_world=8),
    ppo=PPOConfig(num_epochs=1, num_minibatches=2),
    refiner=RefinerParams(encoder=ENC, actor_hidden=(32,), critic_hidden=(32,)),
)


class Recorder(NullReporter):
    """Keeps metrics; asks to stop once `stop_after` iterations were reported."""

    def __init__(self, stop_after: int | None = None):
        self.metrics: list[tuple[str, float, int | None]] = []
        self.stop_after = stop_after

    def metric(self, name, value, step=None):
        self.metrics.append((name, value, step))

    def should_stop(self):
        done = sum(1 for name, _, _ in self.metrics if name == "loss/ppo")
        return self.stop_after is not None and done >= self.stop_after


def test_resumed_run_continues_iteration_count_and_accumulates_time(tmp_path):
    first = adapt(TINY, tmp_path)
    assert first.iterations == 2
    ck = load_checkpoint(first.checkpoint)
    assert ck["iteration"] == 2 and ck["elapsed_s"] == pytest.approx(first.ett_s)
    rec = Recorder()
    second = adapt(dataclasses.replace(TINY, iterations=4), tmp_path, rec)
    assert second.iterations == 4
    assert second.ett_s > first.ett_s
    steps = sorted({s for n, _, s in rec.metrics if n == "loss/ppo"})
    assert steps == [3, 4]  # numbering continues after the resumed iteration 2
    names = {n for n, _, _ in rec.metrics}
    assert {"reward/distance", "reward/collision", "loss/guide", "lambda", "ett_s"} <= names


def test_resume_from_another_robot_or_variant_is_refused_and_nothing_is_overwritten(tmp_path):
    adapt(dataclasses.replace(TINY, iterations=1), tmp_path)
    before = (tmp_path / "checkpoints" / "last.pt").read_bytes()
    with pytest.raises(ConfigError, match="robot"):
        adapt(dataclasses.replace(TINY, robot="spot"), tmp_path)
    with pytest.raises(ConfigError, match="variant"):
        adapt(dataclasses.replace(TINY, variant="navrl"), tmp_path)
    assert (tmp_path / "checkpoints" / "last.pt").read_bytes() == before


def test_cancel_writes_checkpoint_then_raises(tmp_path):
    with pytest.raises(Cancelled):
        adapt(dataclasses.replace(TINY, iterations=5, checkpoint_every=100), tmp_path, Recorder(stop_after=1))
    assert load_checkpoint(tmp_path / "checkpoints" / "last.pt")["iteration"] == 1


def test_guided_variant_needs_expert_of_its_kind(tmp_path):
    regr = save_expert(tmp_path / "regr.pt", build_expert("regression", RegressionParams(encoder=ENC)))
    with pytest.raises(ConfigError, match="velflow"):
        adapt(dataclasses.replace(TINY, variant="cenav", expert=str(regr)), tmp_path / "run")


def test_guided_run_saves_a_policy_that_eval_can_load(tmp_path):
    flow = save_expert(tmp_path / "flow.pt", build_expert("velflow", VelFlowParams(num_layers=2, hidden=32, encoder=ENC)))
    res = adapt(dataclasses.replace(TINY, variant="cenav", expert=str(flow), iterations=1), tmp_path / "run")
    policy = load_refiner_policy(res.checkpoint)
    assert policy.expert is not None and policy.expert.kind == "velflow"
    state = torch.zeros(3, 7)
    state[:, 0], state[:, 6] = 1.0, 5.0
    cmd = policy.command(torch.full((3, 144), 4.0), state)
    assert cmd.shape == (3, 3)
    from cenav.eval.policies import build_policy

    assert build_policy(str(res.checkpoint), "go2").__class__.__name__ == "RefinerPolicy"
    assert build_policy(str(tmp_path / "run"), "go2").__class__.__name__ == "RefinerPolicy"


def test_minutes_budget_plans_iterations_from_measured_time_and_keeps_schedule(tmp_path):
    flow = save_expert(tmp_path / "flow.pt", build_expert("velflow", VelFlowParams(num_layers=2, hidden=32, encoder=ENC)))
    cfg = dataclasses.replace(TINY, variant="cenav", expert=str(flow), iterations=0, minutes=0.04, estimate_after=2)
    res = adapt(cfg, tmp_path / "run")
    ck = load_checkpoint(res.checkpoint)
    assert res.ett_s >= 0.04 * 60
    planned = ck["planned_iterations"]
    assert planned is not None and planned >= 2
    assert ck["schedule"] == {"start": 0.5, "end": 0.05, "decay_start": round(0.1 * planned),
                              "decay_end": round(0.5 * planned)}


def test_foreign_or_corrupt_files_are_not_refiner_checkpoints(tmp_path):
    from cenav.eval.policies import checkpoint_kind

    flow = save_expert(tmp_path / "flow.pt", build_expert("velflow", VelFlowParams(num_layers=2, hidden=32, encoder=ENC)))
    junk = tmp_path / "junk.pt"
    junk.write_bytes(b"not a checkpoint")
    for path in (flow, junk, tmp_path / "missing.pt"):
        with pytest.raises(ConfigError):
            load_checkpoint(path)
    assert checkpoint_kind(flow) == "velflow"
    with pytest.raises(ConfigError, match="corrupt or unreadable"):
        checkpoint_kind(junk)


@pytest.mark.parametrize("robot", ["go2", "spot", "magicdog", "h1", "hummingbird"])
def test_every_builtin_robot_trains_an_iteration(robot, tmp_path):
    res = adapt(dataclasses.replace(TINY, robot=robot, iterations=1, variant="navrl"), tmp_path)
    assert res.iterations == 1 and load_checkpoint(res.checkpoint)["robot"] == robot
