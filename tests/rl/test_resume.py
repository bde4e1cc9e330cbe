"""Stage-2 resume: an interrupted run continues where it stopped, as if it had not stopped.

What must carry over a stop (the service suspends an adapt on shutdown and resumes it on the
next start): the optimiser's state, the iteration count, the position in the λ schedule, the
training wall-clock already spent against a minutes budget, and the validation curve.
"""

import dataclasses

import pytest
import torch

from cenav.errors import ConfigError
from cenav.models.checkpoint import build_expert, save_expert
from cenav.models.encoder import EncoderParams
from cenav.models.velflow import VelFlowParams
from cenav.reporting import Cancelled, NullReporter
from cenav.rl.adapt import AdaptConfig, TrainingRun, adapt
from cenav.rl.checkpoint import load_checkpoint, resume_point
from cenav.rl.env import EnvParams
from cenav.rl.guidance import LambdaSchedule
from cenav.rl.ppo import PPOConfig
from cenav.rl.refiner import RefinerParams

ENC = EncoderParams(channels=(4, 8, 8), hidden=32, embed_dim=32)
TINY = AdaptConfig(
    robot="go2", variant="cenav", iterations=6, num_envs=8, steps_per_iteration=4,
    validation_suite="smoke", validation_every=2, checkpoint_every=100, world_refresh_every=100,
    env=EnvParams(world_size=12.0, num_obstacles=15, num_worlds=2, goal_min_distance=4.0,
                  max_episode_steps=50, pairs_per_world=8),
    ppo=PPOConfig(num_epochs=1, num_minibatches=2),
    refiner=RefinerParams(encoder=ENC, actor_hidden=(32,), critic_hidden=(32,)),
)


class Recorder(NullReporter):
    """Keeps metrics and params; asks to stop once iteration `stop_at` was reported."""

    def __init__(self, stop_at: int | None = None) -> None:
        self.metrics: list[tuple[str, float, int | None]] = []
        self.params_seen: list[dict[str, object]] = []
        self.stop_at = stop_at

    def metric(self, name, value, step=None):
        self.metrics.append((name, float(value), step))

    def params(self, values):
        self.params_seen.append(dict(values))

    def should_stop(self):
        steps = [s for n, _, s in self.metrics if n == "loss/ppo"]
        return self.stop_at is not None and bool(steps) and steps[-1] >= self.stop_at

    def series(self, name):
        return [(s, v) for n, v, s in self.metrics if n == name]


@pytest.fixture
def flow(tmp_path):
    return str(save_expert(tmp_path / "flow.pt",
                           build_expert("velflow", VelFlowParams(num_layers=2, hidden=32, encoder=ENC))))


def _adam_steps(ckpt) -> set[int]:
    return {int(s["step"]) for s in ckpt["optimizer"]["state"].values()}


def test_an_interrupted_run_resumes_optimiser_iteration_lambda_and_validation_curve(tmp_path, flow):
    cfg = dataclasses.replace(TINY, expert=str(flow))
    first = Recorder(stop_at=3)
    with pytest.raises(Cancelled):
        adapt(cfg, tmp_path / "run", first)
    stopped = load_checkpoint(tmp_path / "run" / "checkpoints" / "last.pt")
    point = resume_point(tmp_path / "run" / "checkpoints" / "last.pt")
    assert point.iteration == stopped["iteration"] == 3  # the cancel checkpoint, not the periodic one
    assert point.validation_points == 1 and point.elapsed_s > 0
    assert _adam_steps(stopped) == {3 * 2}  # 3 iterations x (1 epoch x 2 minibatches)

    second = Recorder()
    res = adapt(cfg, tmp_path / "run", second)
    assert res.iterations == 6
    done = load_checkpoint(res.checkpoint)
    assert _adam_steps(done) == {6 * 2}  # Adam's moments and step count carried over the stop
    assert [s for s, _ in second.series("loss/ppo")] == [4, 5, 6]  # steps keep increasing
    # λ continues the schedule of the planned 6 iterations where it stopped (iteration 3)
    schedule = LambdaSchedule.for_budget(6)
    assert [v for _, v in first.series("lambda") + second.series("lambda")] == pytest.approx(
        [schedule(i) for i in range(6)])
    # one validation curve: the point before the stop is kept, later ones follow it
    assert [h["iteration"] for h in res.history] == [2.0, 4.0, 6.0]
    assert res.history[0] == stopped["history"][0]
    val_steps = [s for s, _ in first.series("val/sr") + second.series("val/sr")]
    assert val_steps == sorted(val_steps) and sorted(set(val_steps)) == [2, 4, 6]
    assert res.ett_s > point.elapsed_s  # training time accumulates across the stop
    assert second.series("resumed_at") == [(3, 3.0)]


def test_a_run_logs_each_metric_once_per_step(tmp_path, flow):
    rec = Recorder()
    adapt(dataclasses.replace(TINY, expert=str(flow)), tmp_path, rec)
    logged = [(name, step) for name, _, step in rec.metrics]
    assert len(logged) == len(set(logged)), sorted(k for k in logged if logged.count(k) > 1)
    assert [s for s, _ in rec.series("val/sr")] == [2, 4, 6]  # the final validation once


def test_resuming_logs_the_same_params_so_one_mlflow_run_can_continue(tmp_path):
    cfg = dataclasses.replace(TINY, variant="pure-rl", validation_suite="", iterations=3)
    first = Recorder(stop_at=1)
    with pytest.raises(Cancelled):
        adapt(cfg, tmp_path, first)
    second = Recorder()
    adapt(cfg, tmp_path, second)
    assert second.params_seen == first.params_seen  # MLflow refuses a changed param value


def test_a_minutes_budget_counts_the_training_time_spent_before_the_stop(tmp_path):
    budget_s = 0.05 * 60
    cfg = dataclasses.replace(TINY, variant="pure-rl", validation_suite="", iterations=0, minutes=0.05,
                              estimate_after=2)
    with pytest.raises(Cancelled):
        adapt(cfg, tmp_path, Recorder(stop_at=3))
    before = load_checkpoint(tmp_path / "checkpoints" / "last.pt")
    assert before["planned_iterations"] is not None and 0 < before["elapsed_s"] < budget_s
    res = adapt(cfg, tmp_path, Recorder())
    after = load_checkpoint(res.checkpoint)
    assert res.ett_s >= budget_s
    # the budget was not restarted: the resumed part trained only what was left (+ one iteration)
    per_iteration = before["elapsed_s"] / before["iteration"]
    assert res.ett_s - before["elapsed_s"] < budget_s - before["elapsed_s"] + 3 * per_iteration + 0.5
    assert after["planned_iterations"] == before["planned_iterations"]  # the frozen N of the λ schedule


def _run(cfg: AdaptConfig, out) -> TrainingRun:
    return TrainingRun(cfg, cfg.validate(), out)


@pytest.mark.parametrize("where", ["rollout", "update"])
def test_a_stop_inside_an_iteration_abandons_it_and_checkpoints_the_iteration_before(tmp_path, flow, where):
    cfg = dataclasses.replace(TINY, expert=str(flow), ppo=PPOConfig(num_epochs=2, num_minibatches=2))
    per_iteration = 2 * 2  # minibatch steps: epochs x minibatches
    ref = _run(cfg, tmp_path / "ref")
    ref.train_iteration()
    ref.train_iteration()
    run = _run(cfg, tmp_path / "run")
    run.train_iteration()
    run.train_iteration()
    elapsed = run.elapsed_s

    def stop() -> bool:  # two env steps, or two minibatch steps, into iteration 3
        if where == "rollout":
            return run.ppo.storage.step >= 2
        return min(int(st["step"]) for st in run.ppo.optimizer.state.values()) >= 2 * per_iteration + 2

    with pytest.raises(Cancelled, match="adapt cancelled during iteration 3, which was abandoned; the checkpoint holds iteration 2"):
        run.train_iteration(stop)
    assert run.iteration == 2 and run.elapsed_s == elapsed  # the partial iteration's time is not counted
    saved = load_checkpoint(run.last)
    assert saved["iteration"] == 2 and _adam_steps(saved) == {2 * per_iteration}
    # the checkpoint is the one a run stopped after iteration 2 would write: weights and RNGs
    for name, value in ref.model.state_dict().items():
        assert torch.equal(saved["model"][name], value), name
    for name, value in ref._rng_state().items():
        assert torch.equal(saved["rng"][name], value), name
    resumed = _run(cfg, tmp_path / "run")
    assert resumed.resume() and resumed.iteration == 2
    resumed.train_iteration()
    assert resumed.iteration == 3


def test_a_user_robots_run_continues_from_a_copy_of_its_checkpoint_with_the_profile_elsewhere(tmp_path):
    """A retry on the service copies the checkpoints into its own job folder, where the
    robot's profile file is written again: the run is matched by the profile's name."""
    import shutil

    import yaml

    from cenav.embodiments import get_profile
    from cenav.embodiments.profiles import profile_to_dict

    doc = yaml.safe_dump(profile_to_dict(get_profile("go2")) | {"name": "cart"})
    files = [tmp_path / job / "robot_cart.yaml" for job in ("job-a", "job-b")]
    for f in files:
        f.parent.mkdir()
        f.write_text(doc)
    cfg = dataclasses.replace(TINY, variant="pure-rl", validation_suite="", iterations=3)
    with pytest.raises(Cancelled):
        adapt(dataclasses.replace(cfg, robot=str(files[0])), tmp_path / "job-a" / "out", Recorder(stop_at=1))
    shutil.copytree(tmp_path / "job-a" / "out" / "checkpoints", tmp_path / "job-b" / "out" / "checkpoints")
    second = Recorder()
    res = adapt(dataclasses.replace(cfg, robot=str(files[1])), tmp_path / "job-b" / "out", second)
    assert res.iterations == 3 and second.series("resumed_at") == [(1, 1.0)]
    other = dataclasses.replace(cfg, robot="spot")
    with pytest.raises(ConfigError, match="holds a run of robot 'cart'"):
        adapt(other, tmp_path / "job-b" / "out")
