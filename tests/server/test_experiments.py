"""Experiments (server/experiments.py): a table's rows once per seed, a subset of its rows,
cells that a results file already holds taken from the file instead of run again, and the
filled table's mean / std / n over seeds."""

from __future__ import annotations

import statistics
from pathlib import Path
from typing import Any

import pytest
from fastapi.testclient import TestClient

from cenav.errors import ConfigError
from cenav.results.paper import ROWS as PAPER_ROWS
from cenav.results.record import LevelResult, MachineInfo, ResultRecord, RunConfig, SuiteInfo
from server.db.session import upgrade_schema
from server.db.store import JobDraft, Store
from server.dispatcher import Dispatcher
from server.experiments import COLUMNS, ROWS, covered_cells, expand_experiment, fill_table
from server.schemas import ExperimentSpec


def _record(method: str, seed: int, sr: float, *, minutes: float | None = 30.0, robot: str = "go2",
            job_id: str | None = None) -> ResultRecord:
    """A results record of `method` (trained unless an evaluation-only method) with SR `sr`
    at every level, SPL sr / 2 and ETT 1800 s."""
    trained = method not in ("dwa", "bc", "dp", "ge-velflow", "ge-regression")
    levels = tuple(LevelResult(n, 100, sr, sr / 2) for n in (100, 300, 500, 700))
    return ResultRecord(
        method=method, job_id=job_id or f"e-{method}-{seed}", adapt_job_id=f"a-{method}-{seed}" if trained else None,
        experiment_id=None,
        config=RunConfig(robot, f"a-{method}-{seed}" if trained else method, method if trained else None, seed,
                         minutes if trained else None, 20 if trained else None, 1024 if trained else None, 1),
        suite=SuiteInfo("paper", 2, "a" * 64), levels=levels, msr=sr, mspl=sr / 2,
        ett_s=1800.0 if trained else None, time_to_90_s=None, curve=(), expert=None, git_commit="abc",
        machine=MachineInfo(2, "2.13.0", "cpu", 1), spec={"evaluate": {}}, exported_at="2026-12-15T17:00:00Z")


class _NoActors:
    """An actor class that must not be used: experiments run no worker."""

    def options(self, **_: object) -> None:
        raise AssertionError("the dispatcher started a worker for an experiment")


def _total(client: TestClient) -> int:
    return client.get("/api/jobs").json()["total"]


def _post(client: TestClient, **spec: Any) -> Any:
    return client.post("/api/jobs", json={"kind": "experiment", "spec": spec})


# ---- expansion ---------------------------------------------------------------------------

def test_every_row_is_expanded_once_per_seed_adapt_rows_with_the_seed_on_both_jobs() -> None:
    rows = expand_experiment(ExperimentSpec(table="ablation", minutes=30.0, seeds=[0, 1, 2], num_envs=256))
    assert len(rows) == 3 * len(ROWS["ablation"])
    assert [(r.method, r.seed) for r in rows[:3]] == [("CE-Nav", 0), ("CE-Nav", 1), ("CE-Nav", 2)]
    for r in rows:
        assert r.evaluate.seed == r.seed and r.evaluate.suite == "paper"
        if r.adapt is not None:
            assert (r.adapt.seed, r.adapt.minutes, r.adapt.num_envs) == (r.seed, 30.0, 256)
    ge = [r for r in rows if r.method == "GE-Only velflow"]
    assert [(r.adapt, r.evaluate.policy, r.seed) for r in ge] == [(None, "velflow", 0), (None, "velflow", 1),
                                                                  (None, "velflow", 2)]


def test_a_rows_subset_expands_only_those_rows_in_table_order() -> None:
    spec = ExperimentSpec(table="ablation", seeds=[4, 7], rows=["CE-Nav pure-rl", "CE-Nav"])
    rows = expand_experiment(spec)
    assert [(r.method, r.seed) for r in rows] == [("CE-Nav", 4), ("CE-Nav", 7), ("CE-Nav pure-rl", 4),
                                                  ("CE-Nav pure-rl", 7)]
    assert [r.adapt.variant for r in rows if r.adapt is not None] == ["cenav", "cenav", "pure-rl", "pure-rl"]
    assert len(expand_experiment(ExperimentSpec(table="main"))) == len(ROWS["main"])  # default: seed 0


def test_the_row_labels_of_expansion_and_of_the_paper_tables_are_the_same() -> None:
    for table, rows in ROWS.items():
        assert [label for label, _ in rows] == [r.label for r in PAPER_ROWS[table]]


# ---- validation --------------------------------------------------------------------------

@pytest.mark.parametrize(
    ("spec", "field", "text"),
    [
        ({"table": "ablation", "seeds": []}, "seeds", "at least 1"),
        ({"table": "ablation", "seeds": list(range(11))}, "seeds", "at most 10"),
        ({"table": "ablation", "seeds": [0, 1, 0]}, "seeds", "distinct"),
        ({"table": "ablation", "seeds": [-1]}, "seeds", "greater than or equal to 0"),
        ({"table": "ablation", "seeds": [2**31]}, "seeds", "less than or equal to"),
        ({"table": "ablation", "seeds": [True]}, "seeds", "integer"),
        ({"table": "ablation", "seeds": ["1"]}, "seeds", "integer"),
        ({"table": "ablation", "rows": ["CE-Nav", "Magic"]}, "rows", "'Magic'"),
        ({"table": "main", "rows": ["CE-Nav"]}, "rows", "valid: 'DWA', 'BC', 'DP', 'NavRL', 'Ours'"),
        ({"table": "main", "rows": ["DWA", "DWA"]}, "rows", "distinct"),
        ({"table": "main", "rows": []}, "rows", "at least 1"),
        ({"table": "main", "num_envs": 0}, "num_envs", "greater than or equal to 1"),
        ({"table": "main", "num_envs": 5000}, "num_envs", "less than or equal to 4096"),
        ({"table": "main", "threads": 1}, "threads", "Extra inputs"),
        ({"table": "main", "robot": "spot"}, "robot", "robot must be 'go2', got 'spot'"),
        ({"table": "cross", "robot": "h1"}, "robot", "table 'cross' runs each row on the robot it names"),
    ],
)
def test_bad_experiment_specs_are_a_422_naming_the_field_and_nothing_is_written(
    client: TestClient, spec: dict[str, Any], field: str, text: str
) -> None:
    resp = _post(client, **spec)
    assert resp.status_code == 422, resp.text
    hits = [d for d in resp.json()["detail"] if field in [str(p) for p in d["loc"]]]
    assert hits and any(text in d["msg"] for d in hits), resp.json()["detail"]
    assert _total(client) == 0


def test_the_pretrains_chained_for_an_experiment_are_its_children_and_cancel_with_it(client: TestClient) -> None:
    resp = _post(client, table="main", rows=["BC", "DP"])  # no BC/DP checkpoint installed: each chains a pretrain
    assert resp.status_code == 201, resp.text
    exp = resp.json()["id"]
    children = client.get("/api/jobs", params={"parent_id": exp}).json()["items"]
    pretrains = [j for j in children if j["kind"] == "pretrain"]
    assert sorted(j["spec"]["baseline"] for j in pretrains) == ["bc", "dp"]
    assert client.post(f"/api/jobs/{exp}/cancel").json()["state"] == "cancelled"
    states = {j["id"]: j["state"] for j in client.get("/api/jobs", params={"parent_id": exp}).json()["items"]}
    assert set(states.values()) == {"cancelled"} and len(states) == len(children) == 4
    # no worker ran any of them, yet each log says why it ended (`cenav-cli logs` showed nothing)
    for jid in [exp, *states]:
        lines = client.get(f"/api/jobs/{jid}/logs").json()["lines"]
        why = "cancel requested" if jid == exp else f"cancel requested through {exp}"
        assert len(lines) == 1 and lines[0].endswith(
            f"INFO server.api: {why}; cancelled before start: no worker had started it"), lines


def test_a_retried_cancelled_experiment_is_planned_again_with_new_children(client: TestClient) -> None:
    exp = _post(client, table="main", rows=["DWA"], seeds=[0, 1]).json()["id"]
    client.post(f"/api/jobs/{exp}/cancel")
    again = client.post(f"/api/jobs/{exp}/retry")
    assert again.status_code == 201, again.text
    new = again.json()
    assert new["kind"] == "experiment" and new["retry_of"] == exp and new["state"] == "queued"
    children = client.get("/api/jobs", params={"parent_id": new["id"]}).json()["items"]
    assert len(children) == 2 and {c["state"] for c in children} == {"queued"}
    assert sorted(new["depends_on"]) == sorted(c["id"] for c in children)


def test_an_experiment_waits_on_the_retry_of_a_failed_child_and_its_table_reads_the_retry(
    client: TestClient, tmp_path: Path
) -> None:
    exp = _post(client, table="main", rows=["DWA"], seeds=[0, 1]).json()
    store: Store = client.app.state.store  # type: ignore[attr-defined]
    first, second = exp["depends_on"]
    assert store.finish(first, "failed", error="lost") and store.finish(second, "succeeded", metrics={"msr": 0.5})
    again = client.post(f"/api/jobs/{first}/retry").json()["id"]
    store.mark_dispatched(again, "w")  # a worker has it: the dispatcher leaves it alone
    dispatcher = Dispatcher(store, _NoActors(), jobs_dir=tmp_path / "jobs", tracking_uri="http://127.0.0.1:9")
    dispatcher.tick()  # before: both children were final, so the table was filled without the retry
    waiting = store.get_job(exp["id"])
    assert waiting is not None and waiting.state == "queued"
    assert waiting.depends_on == [again, second]
    assert [e["eval_job"] for e in waiting.inputs["layout"]] == [again, second]
    assert store.finish(again, "succeeded", metrics={"msr": 0.7})
    dispatcher.tick()
    done = store.get_job(exp["id"])
    assert done is not None and done.state == "succeeded", done.error
    msr = done.result["table"]["rows"][0]["cells"]["msr"]
    assert (msr["value"], msr["n"], msr["job_ids"]) == (pytest.approx(0.6), 2, [again, second])
    log = (tmp_path / "jobs" / exp["id"] / "job.log").read_text()
    assert f"child {first} (failed) is replaced by its retry {again}" in log


def _ended_experiment(client: TestClient, tmp_path: Path, seeds: int) -> tuple[dict[str, Any], list[str], Store]:
    """An experiment of DWA over `seeds` seeds whose children all failed but seed 1's."""
    exp = _post(client, table="main", rows=["DWA"], seeds=list(range(seeds))).json()
    store: Store = client.app.state.store  # type: ignore[attr-defined]
    for i, child in enumerate(exp["depends_on"]):
        assert store.finish(child, "succeeded", metrics={"msr": 0.5}) if i == 1 else store.finish(child, "failed")
    Dispatcher(store, _NoActors(), jobs_dir=tmp_path / "jobs", tracking_uri="http://127.0.0.1:9").tick()
    assert store.get_job(exp["id"]).state == "failed"  # type: ignore[union-attr]  # table partly filled
    return exp, exp["depends_on"], store


def test_a_retried_experiment_takes_the_cells_whose_evaluation_succeeded_or_is_being_retried(
    client: TestClient, tmp_path: Path
) -> None:
    exp, (_a, b, c, d), store = _ended_experiment(client, tmp_path, 4)
    c_again = client.post(f"/api/jobs/{c}/retry").json()["id"]  # retried after the experiment ended ...
    assert store.finish(c_again, "succeeded", metrics={"msr": 0.9})  # ... and it succeeded
    d_again = client.post(f"/api/jobs/{d}/retry").json()["id"]  # still queued: not run a second time
    retried = client.post(f"/api/jobs/{exp['id']}/retry").json()
    children = client.get("/api/jobs", params={"parent_id": retried["id"]}).json()["items"]
    assert [j["spec"]["seed"] for j in children] == [0]  # only the seed with nothing to take runs again
    new = children[0]["id"]
    layout = store.get_job(retried["id"]).inputs["layout"]  # type: ignore[union-attr]
    assert [(e["seed"], e["eval_job"]) for e in layout] == [(0, new), (1, b), (2, c_again), (3, d_again)]
    assert retried["depends_on"] == [new, b, c_again, d_again]
    assert store.finish(new, "succeeded", metrics={"msr": 0.1}) and store.finish(d_again, "succeeded", metrics={"msr": 0.3})
    Dispatcher(store, _NoActors(), jobs_dir=tmp_path / "jobs", tracking_uri="http://127.0.0.1:9").tick()
    done = store.get_job(retried["id"])
    assert done is not None and done.state == "succeeded", done.error
    msr = done.result["table"]["rows"][0]["cells"]["msr"]
    assert (msr["value"], msr["n"], msr["job_ids"]) == (pytest.approx(0.45), 4, [new, b, c_again, d_again])


def test_a_cancel_of_a_retried_experiment_reaches_the_running_jobs_it_took(client: TestClient, tmp_path: Path) -> None:
    exp, (a, b), store = _ended_experiment(client, tmp_path, 2)
    a_again = client.post(f"/api/jobs/{a}/retry").json()["id"]  # its parent is the first experiment
    retried = client.post(f"/api/jobs/{exp['id']}/retry").json()
    assert retried["depends_on"] == [a_again, b]
    assert client.post(f"/api/jobs/{retried['id']}/cancel").json()["state"] == "cancelled"
    assert store.get_job(a_again).state == "cancelled"  # type: ignore[union-attr]
    assert store.get_job(b).state == "succeeded"  # type: ignore[union-attr]


def _trained_experiment(client: TestClient, seeds: int) -> tuple[dict[str, Any], list[tuple[str, str]], Store]:
    """An experiment of pure RL over `seeds` seeds: (its job, [(adapt, evaluate) per seed], store)."""
    exp = _post(client, table="ablation", rows=["CE-Nav pure-rl"], seeds=list(range(seeds)), minutes=1.0).json()
    store: Store = client.app.state.store  # type: ignore[attr-defined]
    layout = store.get_job(exp["id"]).inputs["layout"]  # type: ignore[union-attr]
    return exp, [(e["adapt_job"], e["eval_job"]) for e in layout], store


def test_a_retried_training_of_a_waiting_experiment_has_its_evaluation_retried_and_the_table_reads_both(
    client: TestClient, tmp_path: Path
) -> None:
    exp, [(train, ev), (train1, ev1)], store = _trained_experiment(client, 2)
    dispatcher = Dispatcher(store, _NoActors(), jobs_dir=tmp_path / "jobs", tracking_uri="http://127.0.0.1:9")
    store.mark_dispatched(train1, "w")  # seed 1 still trains: the experiment waits
    assert store.finish(train, "failed", error="lost")
    dispatcher.tick()  # seed 0's evaluation cannot start
    assert store.get_job(ev).state == "failed"  # type: ignore[union-attr]
    train_again = client.post(f"/api/jobs/{train}/retry").json()["id"]
    store.mark_dispatched(train_again, "w")
    dispatcher.tick()  # before: the cell stayed failed, and the log said to retry the evaluation
    waiting = store.get_job(exp["id"])
    assert waiting is not None and waiting.state == "queued"
    (ev_again,) = [j for j in store.get_jobs(waiting.depends_on) if j.retry_of == ev]
    assert (ev_again.depends_on, ev_again.inputs["policy_from_job"], ev_again.spec["policy"]) == (
        [train_again], train_again, train_again)  # the results file's config names the policy it measured
    assert ev_again.parent_id == exp["id"]  # a cancel of the experiment reaches it
    assert set(waiting.depends_on) == {train_again, ev_again.id, train1, ev1}
    assert [(e["adapt_job"], e["eval_job"]) for e in waiting.inputs["layout"]] == [(train_again, ev_again.id),
                                                                                 (train1, ev1)]
    dispatcher.tick()  # the evaluation is made once
    assert [j.id for j in store.list_jobs(limit=100)[0] if j.retry_of == ev] == [ev_again.id]
    for job, sr in ((train_again, None), (ev_again.id, 0.7), (train1, None), (ev1, 0.5)):
        assert store.finish(job, "succeeded", metrics={"sr_no100": sr} if sr else None)
    dispatcher.tick()
    done = store.get_job(exp["id"])
    assert done is not None and done.state == "succeeded", done.error
    cell = done.result["table"]["rows"][0]["cells"]["sr_no100"]
    assert (cell["value"], cell["n"], cell["job_ids"]) == (pytest.approx(0.6), 2, [ev_again.id, ev1])
    log = (tmp_path / "jobs" / exp["id"] / "job.log").read_text()
    assert f"child {ev} (its training is retried as {train_again}) is replaced by its retry {ev_again.id}" in log


def test_a_retried_experiment_takes_a_good_training_whose_evaluation_failed_and_evaluates_it_again(
    client: TestClient, tmp_path: Path
) -> None:
    exp, [(train, ev), (train1, ev1)], store = _trained_experiment(client, 2)
    assert store.finish(train, "succeeded") and store.finish(ev, "failed", error="a bug in the evaluation")
    assert store.finish(train1, "failed", error="lost") and store.finish(ev1, "failed", error="dependency")
    Dispatcher(store, _NoActors(), jobs_dir=tmp_path / "jobs", tracking_uri="http://127.0.0.1:9").tick()
    assert store.get_job(exp["id"]).state == "failed"  # type: ignore[union-attr]
    train1_again = client.post(f"/api/jobs/{train1}/retry").json()["id"]  # after the experiment ended
    retried = client.post(f"/api/jobs/{exp['id']}/retry").json()
    ids = [j["id"] for j in client.get("/api/jobs", params={"parent_id": retried["id"]}).json()["items"]]
    children = store.get_jobs(ids)
    assert sorted(j.kind for j in children) == ["evaluate", "evaluate"]  # no training runs again
    layout = store.get_job(retried["id"]).inputs["layout"]  # type: ignore[union-attr]
    assert [e["adapt_job"] for e in layout] == [train, train1_again]
    by_policy = {j.inputs["policy_from_job"]: j for j in children}
    assert [e["eval_job"] for e in layout] == [by_policy[train].id, by_policy[train1_again].id]
    assert by_policy[train1_again].depends_on == [train1_again]
    assert retried["depends_on"] == [train, by_policy[train].id, train1_again, by_policy[train1_again].id]



def test_a_training_retried_before_its_evaluation_failed_still_has_the_evaluation_retried(
    client: TestClient, tmp_path: Path
) -> None:
    exp, [(train, ev), (train1, _)], store = _trained_experiment(client, 2)
    dispatcher = Dispatcher(store, _NoActors(), jobs_dir=tmp_path / "jobs", tracking_uri="http://127.0.0.1:9")
    store.mark_dispatched(train1, "w")
    assert store.finish(train, "failed", error="lost")
    train_again = client.post(f"/api/jobs/{train}/retry").json()["id"]  # before any tick saw the failure
    store.mark_dispatched(train_again, "w")
    dispatcher.tick()  # the experiment takes the training's retry while its evaluation still waits ...
    assert store.get_job(ev).state == "failed"  # type: ignore[union-attr]  # ... which then fails
    dispatcher.tick()
    waiting = store.get_job(exp["id"])
    assert waiting is not None and waiting.state == "queued"
    (ev_again,) = [j for j in store.get_jobs(waiting.depends_on) if j.retry_of == ev]
    assert ev_again.depends_on == [train_again]
    assert waiting.inputs["layout"][0]["eval_job"] == ev_again.id


def test_an_evaluation_a_user_cancelled_is_not_retried_with_its_training(client: TestClient, tmp_path: Path) -> None:
    exp, [(train, ev), (train1, _)], store = _trained_experiment(client, 2)
    store.mark_dispatched(train1, "w")
    assert client.post(f"/api/jobs/{ev}/cancel").json()["state"] == "cancelled"
    assert store.finish(train, "failed", error="lost")
    store.mark_dispatched(client.post(f"/api/jobs/{train}/retry").json()["id"], "w")
    dispatcher = Dispatcher(store, _NoActors(), jobs_dir=tmp_path / "jobs", tracking_uri="http://127.0.0.1:9")
    dispatcher.tick()
    dispatcher.tick()
    assert not [j for j in store.list_jobs(limit=100)[0] if j.retry_of == ev]
    assert store.get_job(exp["id"]).inputs["layout"][0]["eval_job"] == ev  # type: ignore[union-attr]


def test_a_retried_experiment_does_not_take_a_training_whose_cancel_was_asked_for(
    client: TestClient, tmp_path: Path
) -> None:
    exp, [(train, ev)], store = _trained_experiment(client, 1)
    assert store.mark_dispatched(train, "w") and store.mark_running(train, None)
    assert client.post(f"/api/jobs/{exp['id']}/cancel").json()["state"] == "cancelled"
    held = store.get_job(train)
    assert held is not None and held.state == "running" and held.cancel_requested_at is not None  # its grace
    assert store.get_job(ev).state == "cancelled"  # type: ignore[union-attr]
    retried = client.post(f"/api/jobs/{exp['id']}/retry").json()
    children = client.get("/api/jobs", params={"parent_id": retried["id"]}).json()["items"]
    assert sorted(j["kind"] for j in children) == ["adapt", "evaluate"]  # the cell is trained again
    assert train not in retried["depends_on"]


# ---- cells covered by results files ------------------------------------------------------

def test_a_cell_a_results_file_holds_is_not_planned_and_its_values_fill_the_table(
    client: TestClient, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.chdir(tmp_path)  # results_dir is relative to the service's working directory
    on_file = _record("pure-rl", 1, 0.6)
    on_file.save(tmp_path / "results" / "ablation" / "pure-rl-go2-seed1-e-pure-rl-1.json")
    _record("pure-rl", 5, 0.1).save(tmp_path / "results" / "ablation" / "other-seed.json")  # not asked for
    _record("cenav", 1, 0.9).save(tmp_path / "results" / "main" / "elsewhere.json")  # another table's folder
    resp = _post(client, table="ablation", minutes=30.0, seeds=[0, 1, 2], rows=["CE-Nav pure-rl", "GE-Only velflow"],
                 results_dir="results")
    assert resp.status_code == 201, resp.text
    exp = resp.json()
    store: Store = client.app.state.store  # type: ignore[attr-defined]
    children = store.get_jobs(exp["depends_on"])
    adapts = sorted(j.spec["seed"] for j in children if j.kind == "adapt")
    evals = sorted((j.spec["policy"] == "velflow", j.spec["seed"]) for j in children if j.kind == "evaluate")
    assert adapts == [0, 2]  # pure-rl seed 1 is on file
    assert evals == [(False, 0), (False, 2), (True, 0), (True, 1), (True, 2)]
    layout = store.get_job(exp["id"]).inputs["layout"]
    assert [(e["method"], e["seed"], e["eval_job"] is None) for e in layout] == [
        ("CE-Nav pure-rl", 0, False), ("CE-Nav pure-rl", 1, True), ("CE-Nav pure-rl", 2, False),
        ("GE-Only velflow", 0, False), ("GE-Only velflow", 1, False), ("GE-Only velflow", 2, False)]
    cover = layout[1]["covered_by"]
    assert cover["file"] == "results/ablation/pure-rl-go2-seed1-e-pure-rl-1.json"
    assert cover["job_id"] == "e-pure-rl-1" and cover["values"]["sr_no300"] == 0.6

    table = client.get("/api/results", params={"table": "ablation"}).json()
    row = next(r for r in table["rows"] if r["method"] == "CE-Nav pure-rl")
    sr, ett = row["cells"]["sr_no300"], row["cells"]["ett_h"]
    assert (sr["value"], sr["n"], sr["std"], sr["state"]) == (0.6, 1, None, "queued")  # 2 seeds still queued
    assert sr["files"] == [cover["file"]] and sr["paper"] == 0.64
    assert (ett["value"], ett["n"]) == (0.5, 1) and "a-pure-rl-1" in ett["job_ids"]

    seed0 = next(j for j in children if j.kind == "evaluate" and j.spec["policy"] != "velflow" and j.spec["seed"] == 0)
    store.finish(seed0.id, "succeeded", metrics={"sr_no300": 0.4})
    sr = next(r for r in client.get("/api/results", params={"table": "ablation"}).json()["rows"]
              if r["method"] == "CE-Nav pure-rl")["cells"]["sr_no300"]
    assert (sr["n"], sr["value"]) == (2, pytest.approx(0.5)) and sr["std"] == pytest.approx(statistics.stdev([0.4, 0.6]))


def test_an_experiment_whose_every_cell_is_on_file_plans_no_child(
    client: TestClient, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.chdir(tmp_path)
    for seed, sr in ((0, 0.5), (1, 0.7)):
        _record("dwa", seed, sr).save(tmp_path / "r" / "main" / f"dwa-{seed}.json")
    resp = _post(client, table="main", seeds=[0, 1], rows=["DWA"], results_dir="r")
    assert resp.status_code == 201, resp.text
    assert resp.json()["depends_on"] == [] and _total(client) == 1
    store: Store = client.app.state.store  # type: ignore[attr-defined]
    dispatcher = Dispatcher(store, _NoActors(), jobs_dir=tmp_path / "jobs", tracking_uri="http://127.0.0.1:9")
    dispatcher.tick()  # nothing to wait for: the table is filled from the files at once
    done = store.get_job(resp.json()["id"])
    assert done is not None and done.state == "succeeded", done.error
    msr = done.result["table"]["rows"][0]["cells"]["msr"]
    assert (msr["value"], msr["n"], msr["state"]) == (pytest.approx(0.6), 2, "succeeded")
    assert msr["std"] == pytest.approx(statistics.stdev([0.5, 0.7]))
    assert msr["files"] == ["r/main/dwa-0.json", "r/main/dwa-1.json"]
    assert done.result["results"]["files"] == []  # nothing written again
    assert sorted(p.name for p in (tmp_path / "r" / "main").iterdir()) == ["dwa-0.json", "dwa-1.json"]


def test_a_file_of_another_training_budget_refuses_the_experiment_naming_results_dir(
    client: TestClient, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.chdir(tmp_path)
    _record("cenav", 0, 0.8, minutes=60.0).save(tmp_path / "results" / "ablation" / "cenav-60.json")
    resp = _post(client, table="ablation", minutes=30.0, rows=["CE-Nav"], results_dir="results")
    assert resp.status_code == 422, resp.text
    (detail,) = resp.json()["detail"]
    assert detail["loc"][-1] == "results_dir" and "60 min" in detail["msg"] and "30 min" in detail["msg"]
    (tmp_path / "results" / "ablation" / "bad.json").write_text('{"format": "cenav-result"}')
    resp = _post(client, table="ablation", minutes=60.0, rows=["CE-Nav"], results_dir="results")
    assert resp.status_code == 422 and "bad.json" in resp.json()["detail"][0]["msg"]
    assert _total(client) == 0


def test_a_file_of_an_earlier_release_of_the_shipped_expert_refuses_the_experiment(tmp_path: Path) -> None:
    from dataclasses import replace

    from cenav.models.shipped import find_shipped
    from cenav.results.record import ExpertInfo

    today = find_shipped("ge-velflow")
    assert today is not None
    folder = tmp_path / "res" / "ablation"
    old = replace(_record("cenav", 0, 0.8), expert=ExpertInfo("ge-velflow", "7f" * 32, "/old/ge-velflow.pt"))
    old.save(folder / "cenav-old.json")
    spec = ExperimentSpec(table="ablation", minutes=30.0, seeds=[0], rows=["CE-Nav"], results_dir="res")
    with pytest.raises(ConfigError, match=r"cenav-old.json was made with an earlier release of ge-velflow "
                                          r"\(7f7f7f7f7f…\); the shipped one is " + today.sha256[:10]):
        covered_cells(spec, root=tmp_path)
    replace(old, expert=ExpertInfo("ge-velflow", today.sha256, str(today.path))).save(folder / "cenav-old.json")
    assert sorted(covered_cells(spec, root=tmp_path)) == [("CE-Nav", 0)]  # today's release covers the cell
    replace(old, expert=ExpertInfo("my-flow", "7f" * 32, "/x.pt")).save(folder / "cenav-old.json")
    assert sorted(covered_cells(spec, root=tmp_path)) == [("CE-Nav", 0)]  # a user's expert: not a release


def test_covered_cells_match_method_robot_and_seed(tmp_path: Path) -> None:
    folder = tmp_path / "res" / "cross"
    _record("cenav", 0, 0.8, robot="spot").save(folder / "spot0.json")
    _record("cenav", 1, 0.7, robot="go2").save(folder / "go2-1.json")
    _record("navrl", 0, 0.7, robot="h1").save(folder / "navrl.json")  # not a cross-table method
    spec = ExperimentSpec(table="cross", minutes=30.0, seeds=[0, 1], results_dir="res")
    covered = covered_cells(spec, root=tmp_path)
    assert sorted(covered) == [("Spot", 0), ("Unitree Go2", 1)]
    assert covered[("Spot", 0)].values == {"msr": 0.8, "mspl": 0.4}
    assert covered_cells(ExperimentSpec(table="cross", seeds=[0], results_dir="elsewhere"), root=tmp_path) == {}


def test_a_file_anywhere_below_results_dir_covers_a_cell_but_not_one_in_a_superseded_folder(tmp_path: Path) -> None:
    _record("cenav", 0, 0.8).save(tmp_path / "res" / "ablation" / "cenav-go2-0.json")
    _record("cenav", 1, 0.7).save(tmp_path / "res" / "first-release" / "ablation" / "cenav-go2-1.json")
    (tmp_path / "res" / "first-release" / "SUPERSEDED.md").write_text("earlier release\n")
    spec = ExperimentSpec(table="cross", minutes=30.0, seeds=[0, 1], rows=["Unitree Go2"], results_dir="res")
    covered = covered_cells(spec, root=tmp_path)
    assert sorted(covered) == [("Unitree Go2", 0)]  # Table 3's Go2 row is Table 1's CE-Nav cell
    assert covered[("Unitree Go2", 0)].file == "res/ablation/cenav-go2-0.json"


# ---- the filled table --------------------------------------------------------------------

def test_a_cell_is_the_mean_std_and_n_over_its_succeeded_seeds(tmp_path: Path) -> None:
    url = f"sqlite:///{tmp_path / 'jobs.db'}"
    upgrade_schema(url)
    store = Store(url)
    drafts = [JobDraft(kind="adapt", spec={}, id=f"a{s}") for s in range(4)]
    drafts += [JobDraft(kind="evaluate", spec={}, id=f"e{s}") for s in range(4)]
    store.create_jobs(drafts)
    metrics = ({"msr": 0.5, "mspl": 0.25}, {"msr": 0.7, "mspl": 0.35}, {"msr": 0.9})  # seed 2: no mspl
    for s, (m, ett_s) in enumerate(zip(metrics, (3600.0, 7200.0, 1800.0), strict=True)):
        store.finish(f"a{s}", "succeeded", ett_s=ett_s)
        store.finish(f"e{s}", "succeeded", metrics=m)
    layout = [{"method": "Ours", "seed": s, "adapt_job": f"a{s}", "eval_job": f"e{s}"} for s in range(4)]
    layout.append({"method": "DWA", "seed": 0, "adapt_job": None, "eval_job": None})
    jobs = {j.id: j for j in store.get_jobs([d.id for d in drafts])}

    table = fill_table("main", layout, jobs)
    assert [r["method"] for r in table["rows"]] == ["Ours", "DWA"]
    ours = table["rows"][0]["cells"]
    assert ours["msr"]["n"] == 3 and ours["msr"]["value"] == pytest.approx(0.7)
    assert ours["msr"]["std"] == pytest.approx(0.2)  # sample std of 0.5, 0.7, 0.9
    assert ours["msr"]["state"] == "queued"  # seed 3 has not run: the least advanced state
    assert (ours["msr"]["job_id"], ours["msr"]["job_ids"], ours["msr"]["paper"]) == ("e0", ["e0", "e1", "e2", "e3"],
                                                                                     0.8575)
    assert ours["mspl"]["n"] == 2 and ours["mspl"]["value"] == pytest.approx(0.3)
    assert ours["ett_h"]["value"] == pytest.approx((1.0 + 2.0 + 0.5) / 3) and ours["ett_h"]["job_id"] == "a0"

    store.finish("e3", "failed", error="boom")
    one = fill_table("main", layout[3:], {j.id: j for j in store.get_jobs(["a3", "e3"])})
    cell = one["rows"][0]["cells"]["msr"]
    assert (cell["value"], cell["n"], cell["std"], cell["state"]) == (None, 0, None, "failed")
    dwa = table["rows"][1]["cells"]["msr"]
    assert dwa == {"value": None, "paper": 0.64, "job_id": None, "state": None, "n": 0, "std": None,
                   "job_ids": [], "files": []}
    assert table["columns"] == COLUMNS["main"]
