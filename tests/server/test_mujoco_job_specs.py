"""The evaluate job's `engine` / `pairs_per_level` and the `sysid` job spec: accepted as
documented, refused with 422 naming the field, nothing written on a refusal."""

from __future__ import annotations

import pytest
from fastapi.testclient import TestClient
from pydantic import ValidationError

from cenav import vocabulary as vocab
from server.schemas import PROFILE_NAME_PATTERN, EvaluateSpec, SysidSpec


def _post(client: TestClient, kind: str, spec: dict[str, object]):  # type: ignore[no-untyped-def]
    return client.post("/api/jobs", json={"kind": kind, "spec": spec})


def _total(client: TestClient) -> int:
    return client.get("/api/jobs").json()["total"]


def test_an_evaluate_spec_defaults_to_the_fast_engine_on_every_pair() -> None:
    spec = EvaluateSpec(robot="spot")
    assert (spec.engine, spec.pairs_per_level) == ("fast", None)


def test_a_mujoco_evaluate_job_is_queued_with_its_engine_and_pairs(client: TestClient) -> None:
    resp = _post(client, "evaluate", {"robot": "go2", "engine": "mujoco", "pairs_per_level": 5})
    assert resp.status_code == 201, resp.text
    assert resp.json()["spec"]["engine"] == "mujoco" and resp.json()["spec"]["pairs_per_level"] == 5


@pytest.mark.parametrize(("spec", "field"), [
    ({"robot": "spot", "engine": "mujoco"}, "engine 'mujoco' needs a MuJoCo robot"),
    ({"robot": "go2", "engine": "isaac"}, "engine"),
    ({"robot": "go2", "pairs_per_level": 0}, "pairs_per_level"),
    ({"robot": "go2", "pairs_per_level": "5"}, "pairs_per_level"),
    ({"robot": "go2", "engine": "mujoco", "world": {"extent": [8.0, 6.0], "boxes": [[4.0, 3.0, 0.5, 0.5, 0.0]]},
      "pairs": [{"start": [1.0, 3.0], "goal": [7.0, 3.0]}]}, "a user 'world' runs on engine 'fast'"),
    ({"robot": "go2", "suite": "quick", "world": {"extent": [8.0, 6.0], "boxes": [[4.0, 3.0, 0.5, 0.5, 0.0]]},
      "pairs": [{"start": [1.0, 3.0], "goal": [7.0, 3.0]}]}, "give either 'suite' or 'world' (with 'pairs'), not both"),
])
def test_a_bad_evaluate_engine_or_pair_count_is_refused(client: TestClient, spec: dict, field: str) -> None:
    resp = _post(client, "evaluate", spec)
    assert resp.status_code == 422, resp.text
    assert field in resp.text
    assert _total(client) == 0


def test_a_sysid_job_from_a_mujoco_robot_is_queued_under_that_robot(client: TestClient) -> None:
    resp = _post(client, "sysid", {"name": "go2-id", "mujoco": "go2", "duration": 60, "register_robot": True})
    assert resp.status_code == 201, resp.text
    job = resp.json()
    assert job["kind"] == "sysid" and job["spec"]["register_robot"] is True and job["spec"]["trials"] == 256
    assert client.get("/api/jobs", params={"kind": "sysid", "robot": "go2"}).json()["total"] == 1


@pytest.mark.parametrize(("spec", "field"), [
    ({"name": "x"}, "exactly one log source"),
    ({"name": "x", "mujoco": "go2", "csv": "timestamp\n", "like": "go2"}, "exactly one log source"),
    ({"name": "x", "csv": "timestamp,cmd_vx\n"}, "'csv' and 'like' go together"),
    ({"name": "x", "mujoco": "spot"}, "mujoco"),
    ({"name": "go2", "mujoco": "go2"}, "is a built-in robot"),
    ({"name": "Bad Name!", "mujoco": "go2"}, "name"),
    ({"name": "x", "mujoco": "go2", "duration": 0}, "duration"),
    ({"name": "x", "mujoco": "go2", "register_robot": "yes"}, "register_robot"),
    ({"name": "x", "mujoco": "go2", "trials": 0}, "trials"),
    ({"name": "x", "csv": "t\n", "like": "robby"}, "unknown robot 'robby'"),  # refused by the planner
])
def test_a_bad_sysid_spec_is_refused_naming_the_field(client: TestClient, spec: dict, field: str) -> None:
    resp = _post(client, "sysid", spec)
    assert resp.status_code == 422, resp.text
    assert field in resp.text
    assert _total(client) == 0


def test_the_schema_names_agree_with_the_library() -> None:
    from cenav.embodiments.mujoco_plant import mujoco_robots
    from cenav.embodiments.ranges import ROBOT_NAME_PATTERN
    from cenav.eval.runner import ENGINES

    assert PROFILE_NAME_PATTERN == ROBOT_NAME_PATTERN
    assert tuple(mujoco_robots()) == vocab.MUJOCO_ROBOTS
    assert ENGINES == vocab.ENGINES
    assert "sysid" in vocab.JOB_KINDS
    with pytest.raises(ValidationError):
        SysidSpec(name="x", mujoco="go2", colour="red")  # type: ignore[call-arg]
