"""A DAgger round through the API: a pretrain job names the expert that drives its data and
the one it starts from by expert id; bad ids and kinds are refused at the door."""

from __future__ import annotations

import pytest
from fastapi.testclient import TestClient


@pytest.mark.parametrize(
    ("spec", "status", "words"),
    [
        ({"driver": "e-nope"}, 422, ["driver", "unknown expert", "e-nope"]),
        ({"init": "ge-regression"}, 422, ["init", "regression expert", "velflow"]),
        ({"baseline": "bc", "robot": "go2", "driver": "ge-velflow"}, 422, ["driver", "General Experts"]),
        ({"steps": 0}, 422, ["steps"]),
        ({"lr": -1.0}, 422, ["lr"]),
        ({"lr_final": 0.0}, 422, ["lr_final"]),
        ({"weighting": "actions"}, 422, ["weighting", "pairs", "states"]),
    ],
)
def test_a_bad_dagger_pretrain_is_refused_naming_the_field(client: TestClient, spec: dict, status: int, words: list[str]) -> None:
    resp = client.post("/api/jobs", json={"kind": "pretrain", "spec": {"preset": "tiny", **spec}})
    assert resp.status_code == status, resp.text
    assert all(w in resp.text for w in words), resp.text
    assert client.get("/api/jobs").json()["total"] == 0


def test_a_dagger_pretrain_is_queued_with_its_driver_init_steps_lr_and_weighting(client: TestClient) -> None:
    spec = {"preset": "tiny", "driver": "ge-velflow", "init": "ge-velflow", "steps": 20, "lr": 1e-4,
            "lr_final": 1.0, "weighting": "states"}
    resp = client.post("/api/jobs", json={"kind": "pretrain", "spec": spec})
    assert resp.status_code == 201, resp.text
    assert {k: resp.json()["spec"][k] for k in spec} == spec


def test_a_guided_adapt_never_takes_a_dagger_round_a_reweighted_one_or_the_second_shipped_velflow(
        client: TestClient) -> None:
    from server.db.models import Expert

    spec = {"preset": "tiny", "driver": "ge-velflow", "init": "ge-velflow", "steps": 20}
    dagger = client.post("/api/jobs", json={"kind": "pretrain", "spec": spec}).json()["id"]
    reweighted = {"preset": "tiny", "weighting": "states", "steps": 20}  # fresh weights, another objective
    rew = client.post("/api/jobs", json={"kind": "pretrain", "spec": reweighted}).json()["id"]
    adapt = {"robot": "go2", "variant": "cenav", "iterations": 1}
    job = client.post("/api/jobs", json={"kind": "adapt", "spec": adapt}).json()
    store = client.app.state.store
    assert store.get_job(job["id"]).inputs == {"expert_id": "ge-velflow"} and job["depends_on"] == []
    with store.writing.begin() as s:  # a service whose ge-velflow was removed, and whose two jobs have
        s.delete(s.get(Expert, "ge-velflow"))  # trained: neither of their experts is taken
        s.add_all([Expert(id="e-dagger", kind="velflow", job_id=dagger, path="/x/dagger.pt"),
                   Expert(id="e-rew", kind="velflow", job_id=rew, path="/x/rew.pt")])
    job = client.post("/api/jobs", json={"kind": "adapt", "spec": {**adapt, "seed": 1}}).json()
    (dep,) = job["depends_on"]
    chained = client.get(f"/api/jobs/{dep}").json()["spec"]
    assert chained["driver"] is None and chained["init"] is None and chained["weighting"] is None
    plain = client.post("/api/jobs", json={"kind": "pretrain", "spec": {"preset": "tiny", "steps": 20}}).json()["id"]
    with store.writing.begin() as s:  # a plain pretrain's expert is
        s.add(Expert(id="e-plain", kind="velflow", job_id=plain, path="/x/plain.pt"))
    job = client.post("/api/jobs", json={"kind": "adapt", "spec": {**adapt, "seed": 2}}).json()
    assert store.get_job(job["id"]).inputs == {"expert_id": "e-plain"} and job["depends_on"] == []
