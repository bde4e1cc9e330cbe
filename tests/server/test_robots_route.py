"""POST /api/robots: every number in its physical range, a safe name, nothing stored before it
validated; the tracking error measured once in the background, stored, never re-measured."""

from __future__ import annotations

import copy
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest
from fastapi.testclient import TestClient

from server.app import create_app
from server.settings import Settings


def _doc(name: str = "wheelie", **controller: object) -> dict[str, Any]:
    return {"name": name, "radius": 0.3, "limits": {"vx": 1.0, "vy": 0.5, "vyaw": 1.0},
            "controller": {"latency": 0.05, "substeps": 4, **controller}}


def _names(client: TestClient) -> list[str]:
    return [r["name"] for r in client.get("/api/robots").json()["items"]]


def _locs(resp) -> list[str]:  # type: ignore[no-untyped-def]
    return [".".join(str(p) for p in d["loc"]) for d in resp.json()["detail"]]


@pytest.mark.parametrize(
    ("change", "loc"),
    [
        ({"controller": {"substeps": 2000}}, "body.controller.substeps"),
        ({"controller": {"latency": 1e5}}, "body.controller.latency"),
        ({"controller": {"time_constant": {"vx": 1e308, "vy": 0.2, "vyaw": 0.2}}}, "body.controller.time_constant.vx"),
        ({"controller": {"noise_std": {"vx": 0.1, "vy": 50.0, "vyaw": 0.1}}}, "body.controller.noise_std.vy"),
        ({"limits": {"vx": 1e308, "vy": 0.5, "vyaw": 1.0}}, "body.limits.vx"),
        ({"radius": 1e308}, "body.radius"),
        ({"name": "../../etc"}, "body.name"),
        ({"name": "a/b"}, "body.name"),
        ({"name": "x" * 100_000}, "body.name"),
        ({"source": "s" * 100_000}, "body.source"),
    ],
)
def test_out_of_range_numbers_and_unsafe_names_are_refused_naming_the_field_and_not_stored(
    client: TestClient, change: dict[str, Any], loc: str
) -> None:
    doc = _doc()
    for key, value in change.items():
        if key == "controller":
            doc["controller"] = {**doc["controller"], **value}  # type: ignore[dict-item]
        else:
            doc[key] = value
    started = time.monotonic()
    resp = client.post("/api/robots", json=doc)
    assert time.monotonic() - started < 2.0  # refused before any simulation
    assert resp.status_code == 422, resp.text
    assert loc in _locs(resp), resp.json()
    assert len(resp.text) < 2000  # the 100,000-character name is not echoed whole
    assert client.app.state.store.list_robots() == []  # type: ignore[attr-defined]
    assert "wheelie" not in _names(client)


def test_the_five_builtin_profiles_would_be_accepted_under_another_name(client: TestClient) -> None:
    import yaml

    from cenav.embodiments.profiles import PROFILE_DIR

    for path in sorted(PROFILE_DIR.glob("*.yaml")):
        doc = yaml.safe_load(path.read_text())
        doc["name"] = f"my-{doc['name']}"
        resp = client.post("/api/robots", json=doc)
        assert resp.status_code == 201, (path.name, resp.text)


def test_the_tracking_error_is_measured_in_the_background_once_and_survives_a_restart(
    settings_for: Callable[..., Settings],
) -> None:
    settings = settings_for()
    doc = _doc("wheelie")
    with TestClient(create_app(settings)) as client:
        created = client.post("/api/robots", json=doc)
        assert created.status_code == 201, created.text
        assert created.json()["tracking_error_m"] is None  # not measured on the request path
        client.app.state.tracking.wait(timeout_s=60)  # type: ignore[attr-defined]
        robots = {r["name"]: r for r in client.get("/api/robots").json()["items"]}
        measured = robots["wheelie"]["tracking_error_m"]
        assert measured is not None and 0.0 < measured < 5.0
        assert robots["go2"]["tracking_error_m"] == pytest.approx(0.52, abs=0.05)
        (row,) = client.app.state.store.list_robots()  # type: ignore[attr-defined]
        assert row.tracking_error_m == measured  # stored with the profile
        # mark the stored value: a re-measurement after the restart would overwrite it
        assert client.app.state.store.set_robot_tracking_error("wheelie", copy.deepcopy(doc), 4.321)  # type: ignore[attr-defined]
    with TestClient(create_app(settings)) as client:
        client.app.state.tracking.wait(timeout_s=60)  # type: ignore[attr-defined]
        robots = {r["name"]: r for r in client.get("/api/robots").json()["items"]}
        assert robots["wheelie"]["tracking_error_m"] == 4.321


def test_replacing_a_profile_measures_the_new_one(client: TestClient) -> None:
    assert client.post("/api/robots", json=_doc("wheelie")).status_code == 201
    client.app.state.tracking.wait(timeout_s=60)  # type: ignore[attr-defined]
    first = {r["name"]: r for r in client.get("/api/robots").json()["items"]}["wheelie"]["tracking_error_m"]
    laggy = _doc("wheelie", latency=0.5, time_constant={"vx": 1.5, "vy": 1.5, "vyaw": 1.5})
    replaced = client.post("/api/robots", json=laggy)
    assert replaced.status_code == 200 and replaced.json()["name"] == "wheelie"  # 200: replaced, not added
    client.app.state.tracking.wait(timeout_s=60)  # type: ignore[attr-defined]
    second = {r["name"]: r for r in client.get("/api/robots").json()["items"]}["wheelie"]["tracking_error_m"]
    assert second is not None and first is not None and second > first


def test_a_burst_of_posts_of_one_robot_ends_with_its_last_profile_measured(client: TestClient) -> None:
    from cenav.embodiments.profiles import load_profile
    from cenav.embodiments.tracking import tracking_error

    docs = [_doc("wheelie", latency=0.02 * i) for i in range(12)]
    assert [client.post("/api/robots", json=doc).status_code for doc in docs] == [201] + [200] * 11
    client.app.state.tracking.wait(timeout_s=60)  # type: ignore[attr-defined]
    (row,) = client.app.state.store.list_robots()  # type: ignore[attr-defined]
    assert row.document == docs[-1]
    assert row.tracking_error_m == pytest.approx(tracking_error(load_profile(docs[-1])).error_m)


@pytest.mark.parametrize("raw", ["NaN", "Infinity", "-Infinity"])
def test_a_non_finite_profile_number_is_a_422_in_valid_json(client: TestClient, raw: str) -> None:
    import json

    body = '{"name": "w", "radius": ' + raw + ', "limits": {"vx": 1.0, "vy": 0.5, "vyaw": 1.0}}'
    resp = client.post("/api/robots", content=body, headers={"content-type": "application/json"})
    assert resp.status_code == 422
    detail = json.loads(resp.text, parse_constant=lambda c: pytest.fail(f"not JSON: {c}"))["detail"]
    assert ["body", "radius"] == detail[0]["loc"], detail
    assert client.app.state.store.list_robots() == []  # type: ignore[attr-defined]


def test_replacing_a_user_robot_changes_no_job_already_queued_on_it(client: TestClient, tmp_path: Path) -> None:
    import yaml

    from server.db.store import ROBOT_PROFILES
    from workers.kinds import _robot_arg  # what the worker builds the plant from

    assert client.post("/api/robots", json=_doc()).status_code == 201
    queued = client.post("/api/jobs", json={"kind": "evaluate", "spec": {"robot": "wheelie", "policy": "dwa"}})
    assert queued.status_code == 201, queued.text
    wider = {**_doc(), "radius": 0.45}
    assert client.post("/api/robots", json=wider).status_code == 200  # replaced
    store = client.app.state.store  # type: ignore[attr-defined]
    job = store.get_job(queued.json()["id"])
    assert job.inputs[ROBOT_PROFILES]["wheelie"]["radius"] == 0.3
    ran = yaml.safe_load(Path(_robot_arg(store, job, "wheelie", tmp_path)).read_text())
    assert ran["radius"] == 0.3
    later = client.post("/api/jobs", json={"kind": "evaluate", "spec": {"robot": "wheelie", "policy": "dwa"}})
    assert store.get_job(later.json()["id"]).inputs[ROBOT_PROFILES]["wheelie"]["radius"] == 0.45
    retried_from = store.get_job(queued.json()["id"])
    assert store.finish(retried_from.id, "failed", error="x")
    again = client.post(f"/api/jobs/{retried_from.id}/retry").json()["id"]  # a retry runs the same plant
    assert store.get_job(again).inputs[ROBOT_PROFILES]["wheelie"]["radius"] == 0.3
