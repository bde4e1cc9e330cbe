"""Table 2's baselines through the API: a pretrain job with `baseline` + `robot` is
validated at the door, and an evaluation of policy bc | dp waits for the baseline's
pretrain job, chains one, or (once installed) loads it by name."""

from __future__ import annotations

from pathlib import Path

import pytest
from fastapi.testclient import TestClient


def _post(client: TestClient, kind: str, spec: dict) -> dict:
    resp = client.post("/api/jobs", json={"kind": kind, "spec": spec})
    assert resp.status_code == 201, resp.text
    return resp.json()


@pytest.mark.parametrize(
    ("spec", "words"),
    [
        ({"baseline": "bc"}, ["robot"]),  # a baseline learns one robot's episodes
        ({"baseline": "bc", "robot": "go2", "expert": "velflow"}, ["regression", "expert"]),
        ({"baseline": "ppo", "robot": "go2"}, ["baseline"]),
        ({"baseline": "dp", "robot": "robby"}, ["unknown robot", "robby"]),
        ({"baseline": "bc", "robot": "go2", "dataset_pairs": 5}, ["dataset_pairs"]),
    ],
)
def test_a_bad_baseline_pretrain_is_refused_naming_the_field(client: TestClient, spec: dict, words: list[str]) -> None:
    resp = client.post("/api/jobs", json={"kind": "pretrain", "spec": spec})
    assert resp.status_code == 422, resp.text
    assert all(w in resp.text for w in words), resp.text
    assert client.get("/api/jobs").json()["total"] == 0


def test_a_baseline_pretrain_takes_the_baselines_architecture(client: TestClient) -> None:
    job = _post(client, "pretrain", {"preset": "tiny", "baseline": "dp", "robot": "spot", "dataset_pairs": 2000})
    assert job["spec"]["expert"] == "diffusion" and job["spec"]["robot"] == "spot"
    listed = client.get("/api/jobs?robot=spot").json()["items"]
    assert [j["id"] for j in listed] == [job["id"]]  # filed under its robot


def test_an_evaluation_of_a_baseline_waits_for_its_pretrain_or_chains_one(
    client: TestClient, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("CENAV_EXPERTS", str(tmp_path / "experts"))  # none installed
    pre = _post(client, "pretrain", {"preset": "tiny", "baseline": "bc", "robot": "go2"})
    ev = _post(client, "evaluate", {"robot": "go2", "policy": "bc", "suite": "smoke"})
    assert ev["depends_on"] == [pre["id"]]  # the queued baseline pretrain of that robot
    assert client.app.state.store.get_job(ev["id"]).inputs == {"policy_from_job": pre["id"]}
    # another robot has none queued: one pretrain is chained, with the service's chain preset
    ev2 = _post(client, "evaluate", {"robot": "magicdog", "policy": "bc", "suite": "smoke"})
    (dep,) = ev2["depends_on"]
    chained = client.get(f"/api/jobs/{dep}").json()
    assert chained["kind"] == "pretrain"
    assert {k: chained["spec"][k] for k in ("baseline", "robot", "expert")} == {
        "baseline": "bc", "robot": "magicdog", "expert": "regression"}
    # a guided adapt never takes a baseline's pretrain for its expert
    assert all(j["spec"].get("baseline") for j in client.get("/api/jobs?kind=pretrain").json()["items"])
    # cancelling the evaluations cancels the pretrain chained for one, not the one the user submitted
    for job in (ev, ev2):
        assert client.post(f"/api/jobs/{job['id']}/cancel").json()["state"] == "cancelled"
    assert client.get(f"/api/jobs/{dep}").json()["state"] == "cancelled"
    assert client.get(f"/api/jobs/{pre['id']}").json()["state"] == "queued"


def test_an_installed_baseline_is_evaluated_by_name_without_a_pretrain(
    client: TestClient, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("CENAV_EXPERTS", str(tmp_path / "experts"))
    installed = tmp_path / "experts" / "dp-spot.pt"
    installed.parent.mkdir(parents=True)
    installed.write_bytes(b"a checkpoint")  # the planner only checks that it is there
    ev = _post(client, "evaluate", {"robot": "spot", "policy": "dp", "suite": "smoke"})
    assert ev["depends_on"] == []
    assert client.get("/api/jobs").json()["total"] == 1



def test_a_retry_of_an_evaluation_whose_chained_pretrain_a_cancel_reached_runs_the_pretrain_again(
    client: TestClient, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The cancel cascades to the chained pretrain; a retry of the evaluation used to be a 409
    "dependency ... did not succeed; retry it first" for ever, as the retry of the pretrain
    got a new id and the evaluation kept waiting on the cancelled one."""
    monkeypatch.setenv("CENAV_EXPERTS", str(tmp_path / "experts"))  # none installed: one is chained
    ev = _post(client, "evaluate", {"robot": "spot", "policy": "bc", "suite": "smoke"})
    (pre,) = ev["depends_on"]
    client.post(f"/api/jobs/{ev['id']}/cancel")
    assert client.get(f"/api/jobs/{pre}").json()["state"] == "cancelled"
    again = client.post(f"/api/jobs/{ev['id']}/retry")
    assert again.status_code == 201, again.text
    (pre2,) = again.json()["depends_on"]
    retried = client.get(f"/api/jobs/{pre2}").json()
    assert pre2 != pre and retried["retry_of"] == pre and retried["state"] == "queued"
    store = client.app.state.store
    assert store.get_job(again.json()["id"]).inputs == {"policy_from_job": pre2}
    # once more: the pretrain's retry is cancelled with it, and a retry of the pretrain made
    # by hand is what the next retry of the evaluation waits on
    client.post(f"/api/jobs/{again.json()['id']}/cancel")
    by_hand = client.post(f"/api/jobs/{pre2}/retry").json()
    third = client.post(f"/api/jobs/{again.json()['id']}/retry").json()
    assert third["depends_on"] == [by_hand["id"]]
    assert store.get_job(third["id"]).inputs == {"policy_from_job": by_hand["id"]}
