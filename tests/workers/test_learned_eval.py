"""The service evaluates learned policies, user robots and user worlds on real Ray + MLflow.

Each evaluate job goes the whole way: POST /api/jobs → planner → dispatcher → a fresh Ray
worker (which imports only `workers/` and what the job needs) → `cenav` → DB + MLflow.
The learned policies are tiny models made in the test and recorded as the results of
succeeded adapt / pretrain jobs, and one refiner trained by a real adapt job (one PPO
iteration; its default training world pool takes most of its ~40 s here).
"""

from __future__ import annotations

import shutil
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest
from fastapi.testclient import TestClient

from server.app import create_app
from server.db.session import upgrade_schema
from server.db.store import JobDraft, Store
from server.settings import Settings

ROBOT = {  # a user robot: go2's geometry under another name, ideal controller
    "name": "crate-bot", "radius": 0.25,
    "limits": {"vx": 1.0, "vy": 0.5, "vyaw": 1.0}, "source": "test",
}


def _tiny_refiner_run(folder: Path) -> Path:
    """A one-iteration cenav refiner (guided by a tiny untrained VelFlow) trained by the
    library's own `adapt`; returns its checkpoint."""
    from cenav.models.checkpoint import build_expert, save_expert
    from cenav.models.encoder import EncoderParams
    from cenav.models.velflow import VelFlowParams
    from cenav.rl.adapt import AdaptConfig, adapt
    from cenav.rl.env import EnvParams
    from cenav.rl.ppo import PPOConfig
    from cenav.rl.refiner import RefinerParams

    enc = EncoderParams(channels=(4, 8, 8), hidden=32, embed_dim=32)
    flow = save_expert(folder / "flow.pt", build_expert("velflow", VelFlowParams(num_layers=2, hidden=32, encoder=enc)))
    cfg = AdaptConfig(
        robot="go2", variant="cenav", expert=str(flow), iterations=1, num_envs=8, steps_per_iteration=4,
        validation_suite="", checkpoint_every=1, world_refresh_every=1,
        env=EnvParams(world_size=12.0, num_obstacles=15, num_worlds=2, goal_min_distance=4.0,
                      max_episode_steps=50, pairs_per_world=8),
        ppo=PPOConfig(num_epochs=1, num_minibatches=2),
        refiner=RefinerParams(encoder=enc, actor_hidden=(32,), critic_hidden=(32,)),
    )
    return Path(adapt(cfg, folder / "run").checkpoint).resolve()


def _succeeded(store: Store, kind: str, spec: dict, result: dict) -> str:
    (job,) = store.create_jobs([JobDraft(kind=kind, spec=spec, robot=spec.get("robot"))])
    assert store.mark_running(job.id, None)
    assert store.finish(job.id, "succeeded", result=result)
    return job.id


@pytest.fixture(scope="module")
def stack(
    ray_session: None, mlflow_uri: str, tmp_path_factory: pytest.TempPathFactory, finished_job: Callable[..., dict]
) -> Iterator[dict]:
    """The service on real Ray + MLflow, its database already holding one succeeded adapt
    job (a learned refiner), one succeeded velflow pretrain job and its registered expert."""
    from cenav.models.checkpoint import build_expert, save_expert
    from cenav.models.encoder import EncoderParams
    from cenav.models.velflow import VelFlowParams

    tmp = tmp_path_factory.mktemp("learned")
    settings = Settings(data_dir=tmp / "data", mlflow_uri=mlflow_uri, dispatch=True, api_token=None,
                        max_running_jobs=2, cancel_grace_s=5.0, poll_interval_s=0.2,
                        experiment="learned-eval")
    upgrade_schema(settings.db_url)
    store = Store(settings.db_url)
    refiner = _tiny_refiner_run(tmp)
    adapt_id = _succeeded(store, "adapt", {"robot": "go2", "variant": "cenav", "iterations": 1},
                          {"checkpoint_path": str(refiner)})
    enc = EncoderParams(channels=(4, 8, 8), hidden=32, embed_dim=32)
    expert = save_expert(tmp / "expert" / "expert.pt",
                         build_expert("velflow", VelFlowParams(num_layers=2, hidden=32, encoder=enc))).resolve()
    pretrain_id = _succeeded(store, "pretrain", {"preset": "tiny", "expert": "velflow", "seed": 0},
                             {"expert_path": str(expert)})
    store.add_expert("velflow", str(expert), pretrain_id, {})
    # a cancelled adapt: its run folder (last checkpoint + expert copy) where the service keeps it, no result
    (stopped,) = store.create_jobs([JobDraft(kind="adapt", spec={"robot": "go2", "variant": "cenav"}, robot="go2")])
    assert store.mark_running(stopped.id, None) and store.finish(stopped.id, "cancelled")
    shutil.copytree(refiner.parents[1], settings.jobs_dir / stopped.id / "out")
    last = settings.jobs_dir / stopped.id / "out" / "checkpoints" / "last.pt"
    with TestClient(create_app(settings), base_url="http://127.0.0.1") as client:  # a trusted Host
        yield {"client": client, "adapt_id": adapt_id, "pretrain_id": pretrain_id, "mlflow_uri": mlflow_uri,
               "finished": finished_job, "cancelled_id": stopped.id, "cancelled_last": last.resolve()}


def _submit(client: TestClient, body: dict) -> str:
    resp = client.post("/api/jobs", json=body)
    assert resp.status_code == 201, resp.text
    return resp.json()["id"]


def _mlflow_run(stack: dict, job: dict):  # type: ignore[no-untyped-def]
    from mlflow import MlflowClient

    assert job["mlflow_run_id"], job
    return MlflowClient(tracking_uri=stack["mlflow_uri"]).get_run(job["mlflow_run_id"])


def _evaluate(stack: dict, spec: dict, timeout: float = 120.0) -> dict:
    job = stack["finished"](stack["client"], _submit(stack["client"], {"kind": "evaluate", "spec": spec}), timeout)
    assert job["state"] == "succeeded", job.get("error")
    run = _mlflow_run(stack, job)
    assert run.info.status == "FINISHED"
    assert {"msr", "mspl"} <= set(run.data.metrics), run.data.metrics
    assert 0.0 <= run.data.metrics["msr"] <= 1.0
    return {"job": job, "run": run}


def test_a_learned_refiner_is_evaluated_by_its_adapt_job_id(stack: dict) -> None:
    out = _evaluate(stack, {"robot": "go2", "policy": stack["adapt_id"], "suite": "smoke"})
    assert out["run"].data.params["evaluate.policy"].endswith("last.pt")


def test_a_cancelled_adapt_is_evaluated_by_its_job_id_from_its_last_checkpoint(stack: dict) -> None:
    client, job_id = stack["client"], stack["cancelled_id"]
    out = _evaluate(stack, {"robot": "go2", "policy": job_id, "suite": "smoke"})
    assert out["run"].data.params["evaluate.policy"] == str(stack["cancelled_last"])
    # an evaluation of an unfinished run is no results cell
    resp = client.get(f"/api/results/records/{out['job']['id']}")
    assert resp.status_code == 409 and f"adapt job {job_id}, which ended cancelled" in resp.json()["detail"]


def test_an_expert_is_evaluated_by_name_and_by_its_pretrain_job_id(stack: dict) -> None:
    by_name = _evaluate(stack, {"robot": "spot", "policy": "velflow", "suite": "smoke"})
    by_job = _evaluate(stack, {"robot": "spot", "policy": stack["pretrain_id"], "suite": "smoke"})
    # by kind name: the shipped General Expert first (paper §3.2), as the planner resolves it
    assert by_name["run"].data.params["evaluate.policy"].endswith("shipped/ge-velflow.pt")
    assert by_job["run"].data.params["evaluate.policy"].endswith("expert.pt")  # that pretrain's own


@pytest.mark.slow  # ~100 s on 2 loaded cores: the adapt job builds its training worlds
def test_a_robot_added_by_post_runs_evaluate_and_adapt_jobs_with_its_name_logged_once(stack: dict) -> None:
    client = stack["client"]
    resp = client.post("/api/robots", json=ROBOT)
    assert resp.status_code == 201, resp.text
    out = _evaluate(stack, {"robot": "crate-bot", "policy": "dwa", "suite": "smoke"})
    params = out["run"].data.params
    assert params["robot"] == "crate-bot"  # the worker's param: the name
    assert params["evaluate.robot"].endswith("robot_crate-bot.yaml")  # the library's: the file it read
    adapt_id = _submit(client, {"kind": "adapt", "spec": {"robot": "crate-bot", "variant": "pure-rl",
                                                          "iterations": 2, "num_envs": 8, "threads": 2,
                                                          "validation_suite": "smoke", "validation_every": 1}})
    job = stack["finished"](client, adapt_id, timeout=400)
    assert job["state"] == "succeeded", job.get("error")
    assert job["result"]["provenance"]["machine"]["threads"] == 2  # spec.threads reached torch
    run = _mlflow_run(stack, job)
    params = run.data.params
    assert params["robot"] == "crate-bot" and params["adapt.robot"].endswith("robot_crate-bot.yaml")
    # the validation curve as the spec asked: on smoke, after every iteration
    assert (params["adapt.validation_suite"], params["adapt.validation_every"]) == ("smoke", "1")
    from mlflow import MlflowClient

    history = MlflowClient(tracking_uri=stack["mlflow_uri"]).get_metric_history(run.info.run_id, "val/sr")
    assert sorted(m.step for m in history) == [1, 2], history
    # the refiner this service job trained, evaluated by its job id
    _evaluate(stack, {"robot": "crate-bot", "policy": adapt_id, "suite": "smoke"})


def test_an_evaluate_job_on_an_uploaded_user_world_reports_its_pairs(stack: dict) -> None:
    world = {"extent": [8.0, 6.0], "boxes": [[4.0, 3.0, 0.5, 0.5, 0.0]]}
    pairs = [{"start": [1.0, 3.0], "goal": [7.0, 3.0]}, {"start": [1.0, 1.0], "goal": [6.5, 5.0], "yaw": 0.0}]
    out = _evaluate(stack, {"robot": "go2", "policy": "dwa", "world": world, "pairs": pairs})
    assert out["run"].data.params["evaluate.suite_name"] == "user:world.json"
    assert "sr_no1" in out["run"].data.metrics
    assert out["job"]["spec"]["suite"] is None  # it ran on the user's world, not on a suite
    client = stack["client"]
    inside = client.post("/api/jobs", json={"kind": "evaluate", "spec": {
        "robot": "go2", "world": world, "pairs": [{"start": [4.0, 3.0], "goal": [7.0, 3.0]}]}})
    assert inside.status_code == 422  # placement is checked at submission
    assert "pair 0: start (4.00, 3.00) is inside an obstacle" in inside.json()["detail"][0]["msg"]
    wall = {"extent": [8.0, 6.0], "boxes": [[4.0, 3.0, 0.2, 3.0, 0.0]]}  # splits the field: no way across
    bad = client.post("/api/jobs", json={"kind": "evaluate", "spec": {
        "robot": "go2", "world": wall, "pairs": [{"start": [1.0, 3.0], "goal": [7.0, 3.0]}]}})
    job = stack["finished"](client, bad.json()["id"])  # paths are the worker's check
    assert job["state"] == "failed"
    assert "pair 0: no collision-free path from (1.00, 3.00) to (7.00, 3.00)" in job["error"]


def test_a_user_world_spec_is_refused_with_422_naming_the_field(stack: dict) -> None:
    client = stack["client"]
    world = {"extent": [8.0, 6.0], "boxes": [[4.0, 3.0, 0.5, 0.5, 0.0]]}
    for spec, field in (
        ({"robot": "go2", "world": world}, "pairs"),
        ({"robot": "go2", "world": {"extent": [8.0, 6.0]}, "pairs": [{"start": [1, 1], "goal": [2, 2]}]}, "boxes"),
        ({"robot": "go2", "world": {"grid": [[0, 1], [0]], "resolution": 0.1},
          "pairs": [{"start": [0.05, 0.05], "goal": [0.05, 0.15]}]}, "same length"),
        ({"robot": "go2", "world": world, "pairs": [{"start": [1, 1]}]}, "goal"),
    ):
        resp = client.post("/api/jobs", json={"kind": "evaluate", "spec": spec})
        assert resp.status_code == 422, resp.text
        assert field in resp.text


@pytest.mark.slow  # a tiny DWA dataset through the robot's plant, then 30 training steps
def test_a_baseline_trained_by_a_pretrain_job_is_evaluated_by_name_and_exported_as_bc(stack: dict) -> None:
    """Table 2 through the service: pretrain {baseline: bc, robot} → an evaluation of policy
    "bc" queued behind it runs that job's model; the job installs it, so a later evaluation
    by name loads it with no pretrain; the results file names the method bc."""
    import hashlib

    from cenav.results.record import ResultRecord
    from server.results_export import job_record

    client = stack["client"]
    robot = {**ROBOT, "name": "bc-bot"}
    assert client.post("/api/robots", json=robot).status_code == 201
    pre = _submit(client, {"kind": "pretrain", "spec": {"preset": "tiny", "baseline": "bc", "robot": "bc-bot"}})
    installed = None
    try:
        # behind its pretrain (a DWA dataset through the plant, then training): 40 s alone,
        # several times that beside the other test worker
        first = _evaluate(stack, {"robot": "bc-bot", "policy": "bc", "suite": "smoke"}, timeout=400.0)
        assert first["job"]["depends_on"] == [pre]
        pre_job = client.get(f"/api/jobs/{pre}").json()
        assert pre_job["state"] == "succeeded", pre_job.get("error")
        installed = Path(pre_job["result"]["installed_path"])
        assert installed.name == "bc-bc-bot.pt" and installed.is_file()
        assert first["run"].data.params["evaluate.policy"] == pre_job["result"]["expert_path"]
        assert "expert_id" not in pre_job["result"]  # not a General Expert: GET /api/experts does not list it
        assert pre not in {e["job_id"] for e in client.get("/api/experts").json()["items"]}
        second = _evaluate(stack, {"robot": "bc-bot", "policy": "bc", "suite": "smoke"})
        assert second["job"]["depends_on"] == []  # installed: loaded by name
        prov = second["job"]["result"]["provenance"]["expert"]
        assert prov["sha256"] == hashlib.sha256(installed.read_bytes()).hexdigest()
        settings = client.app.state.settings
        for ev in (first, second):
            rec = job_record(client.app.state.store, settings.jobs_dir, ev["job"]["id"])
            assert isinstance(rec, ResultRecord) and rec.method == "bc" and rec.config.robot == "bc-bot"
    finally:
        if installed is not None:
            installed.unlink(missing_ok=True)


def test_a_dagger_round_runs_as_a_pretrain_job_driven_by_the_shipped_expert(stack: dict) -> None:
    """POST a pretrain whose data the shipped VelFlow drives and whose weights start from it:
    the worker relabels the states it visits with DWA's kept sets and registers the result."""
    import torch

    from cenav.expert.dataset import ShardedDataset
    from cenav.models.shipped import find_shipped

    client = stack["client"]
    spec = {"preset": "tiny", "driver": "ge-velflow", "init": "ge-velflow", "steps": 3, "lr": 1e-5,
            "lr_final": 1.0, "weighting": "states"}
    job = stack["finished"](client, _submit(client, {"kind": "pretrain", "spec": spec}), 300.0)
    assert job["state"] == "succeeded", job.get("error")
    sha = find_shipped("ge-velflow").sha256
    expert_path = Path(job["result"]["expert_path"])
    extra = torch.load(expert_path, weights_only=True)["extra"]
    assert extra["driver"] == extra["init"] == f"ge-velflow:{sha}"
    assert (extra["config"]["weighting"], extra["config"]["lr_final_fraction"]) == ("states", 1.0)
    assert extra["config"]["num_threads"] == 1  # spec.threads (default 1, the Ray CPU it holds) reached torch
    assert ShardedDataset(expert_path.parent / "dataset").params["driver"] == f"ge-velflow:{sha}"
    listed = {e["id"]: e for e in client.get("/api/experts").json()["items"]}
    assert listed[job["result"]["expert_id"]]["job_id"] == job["id"]
    run = _mlflow_run(stack, job)
    assert run.data.params["pretrain.driver"] == "ge-velflow" and run.data.params["pretrain.steps"] == "3"
    assert run.data.params["pretrain.weighting"] == "states"
