"""GET /api/results/records/{id} and the experiment export hook, on jobs recorded by hand
(the worker's part is checked end to end in tests/cli/test_results_export.py)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest
from fastapi.testclient import TestClient

from cenav.results.record import ResultRecord
from server.db.store import JobDraft, Store

PROV = {"git_commit": "feedbeef", "machine": {"cores": 2, "torch": "2.13.0", "device": "cpu", "threads": 1},
        "expert": {"name": "ge-velflow", "sha256": "ab" * 32, "path": "/x/ge-velflow.pt"},
        "suite": {"name": "paper", "version": 2, "checksum": "c" * 64}}
LEVELS = [{"num_obstacles": n, "episodes": 100, "successes": int(100 * sr), "collisions": 0, "timeouts": 0,
           "sr": sr, "spl": sr / 2} for n, sr in ((100, 0.8), (300, 0.4), (500, 0.0), (700, 0.0))]


def _finish(store: Store, jobs_dir: Path, job_id: str, report: dict[str, Any], **kw: Any) -> None:
    out = jobs_dir / job_id / "out"
    out.mkdir(parents=True, exist_ok=True)
    (out / "report.json").write_text(json.dumps(report))
    assert store.finish(job_id, "succeeded", **kw)


def _adapt_and_eval(client: TestClient) -> tuple[str, str]:
    store: Store = client.app.state.store  # type: ignore[attr-defined]
    jobs_dir = client.app.state.settings.jobs_dir  # type: ignore[attr-defined]
    adapt, ev = store.create_jobs([
        JobDraft(kind="adapt", robot="go2", spec={"robot": "go2", "variant": "cenav", "expert": None, "minutes": 30.0,
                                                  "iterations": None, "seed": 1, "num_envs": 1024}),
        JobDraft(kind="evaluate", robot="go2", spec={"robot": "go2", "policy": "PLACEHOLDER", "suite": "paper", "seed": 0}),
    ])
    history = [{"iteration": 10.0, "time_s": 600.0, "sr": 0.3, "spl": 0.2},
               {"iteration": 30.0, "time_s": 1800.0, "sr": 0.5, "spl": 0.4}]
    _finish(store, jobs_dir, adapt.id, {"history": history, "iterations": 30, "ett_s": 1800.0, "metrics": {}},
            result={"checkpoint_path": "/x/last.pt", "provenance": PROV}, ett_s=1800.0,
            metrics={"ett_s": 1800.0, "ett_h": 0.5})
    with store.writing.begin() as s:  # the evaluation of that adapt job's policy
        from server.db.models import Job

        row = s.get(Job, ev.id)
        row.inputs = {"policy_from_job": adapt.id}
        row.spec = {**row.spec, "policy": adapt.id}
    _finish(store, jobs_dir, ev.id, {"suite": "paper", "suite_checksum": "c" * 64, "levels": LEVELS,
                                     "metrics": {"msr": 0.3, "mspl": 0.15}, "episodes": ["..."]},
            result={"metrics": {}, "provenance": {**PROV, "expert": None}}, metrics={"msr": 0.3})
    return adapt.id, ev.id


def test_the_record_of_an_evaluation_holds_its_training_run(client: TestClient) -> None:
    adapt_id, ev_id = _adapt_and_eval(client)
    resp = client.get(f"/api/results/records/{ev_id}")
    assert resp.status_code == 200, resp.text
    rec = ResultRecord.from_json(resp.json())
    assert (rec.method, rec.job_id, rec.adapt_job_id) == ("cenav", ev_id, adapt_id)
    assert [lv.sr for lv in rec.levels] == [0.8, 0.4, 0.0, 0.0] and rec.msr == pytest.approx(0.3)
    assert rec.ett_s == 1800.0 and rec.ett_h == 0.5
    assert [(p.time_s, p.iteration, p.sr) for p in rec.curve] == [(600.0, 10, 0.3), (1800.0, 30, 0.5)]
    assert rec.time_to_90_s == 1800.0  # 0.3 < 0.9 * 0.5
    assert (rec.config.seed, rec.config.minutes, rec.config.num_envs, rec.config.threads) == (1, 30.0, 1024, 1)
    assert rec.expert is not None and rec.expert.name == "ge-velflow"  # the adapt job's expert
    assert (rec.suite.name, rec.suite.version) == ("paper", 2) and rec.git_commit == "feedbeef"
    assert rec.machine is not None and rec.machine.cores == 2
    assert rec.spec["adapt"]["variant"] == "cenav"
    assert client.get(f"/api/results/records/{adapt_id}").json()["job_id"] == ev_id  # the adapt job: its eval


def test_jobs_without_results_are_refused_with_the_reason(client: TestClient) -> None:
    store: Store = client.app.state.store  # type: ignore[attr-defined]
    queued, pretrain = store.create_jobs([
        JobDraft(kind="evaluate", robot="go2", spec={"robot": "go2", "policy": "dwa", "suite": "paper", "seed": 0}),
        JobDraft(kind="pretrain", spec={"preset": "quick", "expert": "velflow", "seed": 0}),
    ])
    assert client.get("/api/results/records/nope").status_code == 404
    resp = client.get(f"/api/results/records/{queued.id}")
    assert resp.status_code == 409 and "is queued" in resp.json()["detail"]
    refused = client.get(f"/api/results/records/{pretrain.id}")
    assert refused.status_code == 422 and f"job {pretrain.id} is a pretrain job" in refused.json()["detail"]
    (exp,) = store.create_jobs([JobDraft(kind="experiment", spec={"table": "main"})])
    assert f"job {exp.id} is an experiment job" in client.get(f"/api/results/records/{exp.id}").json()["detail"]
    adapt_id, _ = _adapt_and_eval(client)
    assert client.get(f"/api/results/records/{adapt_id}", params={"method": "magic"}).status_code == 422


def test_an_experiment_writes_its_rows_into_its_results_dir(client: TestClient, tmp_path: Path,
                                                           monkeypatch: pytest.MonkeyPatch) -> None:
    from server.experiments import export_results

    adapt_id, ev_id = _adapt_and_eval(client)
    store: Store = client.app.state.store  # type: ignore[attr-defined]
    (exp,) = store.create_jobs([JobDraft(
        kind="experiment", spec={"table": "main", "robot": "go2", "minutes": 30.0, "results_dir": "results/t1"},
        depends_on=(adapt_id, ev_id),
        inputs={"layout": [{"method": "Ours", "adapt_job": adapt_id, "eval_job": ev_id},
                           {"method": "DWA", "adapt_job": None, "eval_job": None}]})])
    monkeypatch.chdir(tmp_path)  # results_dir is relative to the service's working directory
    out = export_results(store, client.app.state.settings.jobs_dir, exp)  # type: ignore[attr-defined]
    assert out is not None and out["errors"] == []
    (path,) = out["files"]
    assert path == str(tmp_path / "results" / "t1" / "main" / f"cenav-go2-seed1-{ev_id}.json")
    assert ResultRecord.load(path).adapt_job_id == adapt_id
    exp_no_dir = store.create_jobs([JobDraft(kind="experiment", spec={"table": "main"})])[0]
    assert export_results(store, client.app.state.settings.jobs_dir, exp_no_dir) is None  # type: ignore[attr-defined]


def test_an_experiment_results_dir_must_stay_below_the_service(client: TestClient) -> None:
    for bad in ("/etc/cenav", "results/../../x"):
        resp = client.post("/api/jobs", json={"kind": "experiment", "spec": {"table": "main", "results_dir": bad}})
        assert resp.status_code == 422, resp.text
        assert resp.json()["detail"][0]["loc"][-1] == "results_dir"


def test_the_files_table_is_built_from_the_configured_results_dir(settings_for, tmp_path: Path) -> None:
    from server.app import create_app

    folder = tmp_path / "committed"
    with TestClient(create_app(settings_for(results_dir=folder))) as c:
        empty = c.get("/api/results/files", params={"table": "main"})
        assert empty.status_code == 200 and empty.json()["rows"][4]["n"] == 0  # no folder: nothing measured
        _, ev_id = _adapt_and_eval(c)
        ResultRecord.from_json(c.get(f"/api/results/records/{ev_id}").json()).save(folder / "ours.json")
        body = c.get("/api/results/files", params={"table": "main"}).json()
        ours = next(r for r in body["rows"] if r["method"] == "Ours")
        assert body["results_dir"] == str(folder) and ours["n"] == 1
        assert ours["cells"]["msr"]["mean"] == pytest.approx(0.3) and ours["cells"]["msr"]["paper"] == 0.8575
        (folder / "bad.json").write_text('{"format": "cenav-result", "format_version": 1}')
        bad = c.get("/api/results/files", params={"table": "main"})
        assert bad.status_code == 409 and "bad.json: field 'method': missing" in bad.json()["detail"]


def test_an_evaluation_of_a_pretrain_jobs_expert_is_a_ge_only_record(client: TestClient) -> None:
    store: Store = client.app.state.store  # type: ignore[attr-defined]
    jobs_dir = client.app.state.settings.jobs_dir  # type: ignore[attr-defined]
    (pre,) = store.create_jobs([JobDraft(kind="pretrain", spec={"preset": "quick", "expert": "regression", "seed": 0})])
    assert store.finish(pre.id, "succeeded", result={"expert_path": "/x/expert.pt"})
    (ev,) = store.create_jobs([JobDraft(kind="evaluate", robot="go2", inputs={"policy_from_job": pre.id},
                                        spec={"robot": "go2", "policy": pre.id, "suite": "paper", "seed": 0})])
    _finish(store, jobs_dir, ev.id, {"suite": "paper", "suite_checksum": "c" * 64, "levels": LEVELS},
            result={"provenance": PROV})
    rec = ResultRecord.from_json(client.get(f"/api/results/records/{ev.id}").json())
    assert rec.method == "ge-regression" and rec.adapt_job_id is None and rec.curve == () and rec.ett_s is None
    assert rec.expert is not None and rec.expert.name == "ge-velflow"  # as the worker recorded it


def test_an_expert_trained_on_relabelled_states_is_not_filed_as_ge_velflow(client: TestClient) -> None:
    store: Store = client.app.state.store  # type: ignore[attr-defined]
    jobs_dir = client.app.state.settings.jobs_dir  # type: ignore[attr-defined]
    (pre,) = store.create_jobs([JobDraft(kind="pretrain", spec={"preset": "quick", "expert": "velflow", "seed": 0,
                                                                "driver": "ge-velflow", "init": "ge-velflow"})])
    assert store.finish(pre.id, "succeeded", result={"expert_path": "/x/expert.pt"})
    (ev,) = store.create_jobs([JobDraft(kind="evaluate", robot="go2", inputs={"policy_from_job": pre.id},
                                        spec={"robot": "go2", "policy": pre.id, "suite": "paper", "seed": 0})])
    _finish(store, jobs_dir, ev.id, {"suite": "paper", "suite_checksum": "c" * 64, "levels": LEVELS},
            result={"provenance": PROV})
    resp = client.get(f"/api/results/records/{ev.id}")
    assert resp.status_code == 422 and "cannot tell the method" in resp.text, resp.text


def test_a_later_mujoco_evaluation_of_an_adapt_job_does_not_become_its_record(client: TestClient) -> None:
    adapt_id, ev_id = _adapt_and_eval(client)
    store: Store = client.app.state.store  # type: ignore[attr-defined]
    jobs_dir = client.app.state.settings.jobs_dir  # type: ignore[attr-defined]
    (sim2sim,) = store.create_jobs([JobDraft(
        kind="evaluate", robot="go2", inputs={"policy_from_job": adapt_id},
        spec={"robot": "go2", "policy": adapt_id, "suite": "paper", "seed": 0, "engine": "mujoco",
              "pairs_per_level": 5})])
    _finish(store, jobs_dir, sim2sim.id, {"suite": "paper", "suite_checksum": "d" * 64, "levels": LEVELS,
                                          "metrics": {"msr": 0.3, "mspl": 0.15}},
            result={"metrics": {}, "provenance": {**PROV, "expert": None}})
    assert client.get(f"/api/results/records/{adapt_id}").json()["job_id"] == ev_id  # the fast-engine one


def test_a_partial_or_relabelled_evaluation_is_refused_as_a_record(client: TestClient) -> None:
    """A 2-pair evaluation used to export as a whole-suite cell, and `method=dwa` filed a
    GE-only evaluation under DWA's row."""
    store: Store = client.app.state.store  # type: ignore[attr-defined]
    jobs_dir = client.app.state.settings.jobs_dir  # type: ignore[attr-defined]
    report = {"suite": "paper", "suite_checksum": "c" * 64, "levels": LEVELS, "metrics": {"msr": 0.3}}
    few, mj, ge = store.create_jobs([
        JobDraft(kind="evaluate", robot="go2", spec={"robot": "go2", "policy": "ge-velflow", "suite": "paper",
                                                     "seed": 0, "pairs_per_level": 2}),
        JobDraft(kind="evaluate", robot="go2", spec={"robot": "go2", "policy": "dwa", "suite": "paper",
                                                     "seed": 0, "engine": "mujoco"}),
        JobDraft(kind="evaluate", robot="go2", spec={"robot": "go2", "policy": "ge-velflow", "suite": "paper", "seed": 0}),
    ])
    for job in (few, mj, ge):
        _finish(store, jobs_dir, job.id, report, result={"metrics": {}, "provenance": {**PROV, "expert": None}})
    resp = client.get(f"/api/results/records/{few.id}")
    assert resp.status_code == 422, resp.text
    assert f"job {few.id} evaluated only the first 2 pair(s) of each level" in resp.json()["detail"]
    assert "engine 'mujoco'" in client.get(f"/api/results/records/{mj.id}").json()["detail"]
    relabelled = client.get(f"/api/results/records/{ge.id}", params={"method": "dwa"})
    assert relabelled.status_code == 422
    assert f"job {ge.id} is an evaluation of ge-velflow; method 'dwa' would" in relabelled.json()["detail"]
    same = client.get(f"/api/results/records/{ge.id}", params={"method": "ge-velflow"})
    assert same.status_code == 200 and same.json()["method"] == "ge-velflow"
