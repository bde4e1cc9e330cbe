"""Bad input is refused with 4xx naming the field, and nothing is written; auth; idempotency."""

from __future__ import annotations

import importlib.util
import json

import pytest
from fastapi.testclient import TestClient


def _total(client: TestClient) -> int:
    return client.get("/api/jobs").json()["total"]


def _locs(resp) -> list[str]:  # type: ignore[no-untyped-def]
    return [".".join(str(p) for p in d["loc"]) + ": " + d["msg"] for d in resp.json()["detail"]]


def _adapt(**spec: object) -> dict[str, object]:
    return {"kind": "adapt", "spec": {"robot": "go2", "variant": "pure-rl", "iterations": 5, **spec}}


@pytest.mark.parametrize(
    ("body", "field"),
    [
        (_adapt(robot="robby"), "robot"),
        (_adapt(minutes=-3.0, iterations=None), "minutes"),
        (_adapt(variant="super-rl"), "variant"),
        (_adapt(num_envs=0), "num_envs"),
        (_adapt(colour="red"), "colour"),
        (_adapt(validation_suite="huge"), "validation_suite"),
        (_adapt(validation_every=-1), "validation_every"),
        ({"kind": "evaluate", "spec": {"robot": "go2", "suite": "huge"}}, "suite"),
        ({"kind": "dance", "spec": {}}, "kind"),
    ],
)
def test_bad_job_specs_are_refused_naming_the_field_and_nothing_is_written(
    client: TestClient, body: dict[str, object], field: str
) -> None:
    resp = client.post("/api/jobs", json=body)
    assert resp.status_code == 422, resp.text
    assert any(field in loc for loc in _locs(resp)), _locs(resp)
    assert _total(client) == 0


def test_both_budgets_are_refused_with_a_message_naming_them(client: TestClient) -> None:
    resp = client.post("/api/jobs", json=_adapt(minutes=5.0, iterations=5))
    assert resp.status_code == 422
    assert "minutes" in resp.text and "iterations" in resp.text
    assert _total(client) == 0


def test_malformed_robot_profile_is_refused_naming_the_field(client: TestClient) -> None:
    resp = client.post("/api/robots", json={"name": "wheelie", "radius": -1.0,
                                            "limits": {"vx": 1.0, "vy": 0.5, "vyaw": 1.0}})
    assert resp.status_code == 422
    assert "radius" in resp.text
    names = [r["name"] for r in client.get("/api/robots").json()["items"]]
    assert "wheelie" not in names


def test_user_robot_profile_is_added_and_becomes_a_known_robot(client: TestClient) -> None:
    doc = {"name": "wheelie", "radius": 0.3, "limits": {"vx": 1.0, "vy": 0.5, "vyaw": 1.0}}
    resp = client.post("/api/robots", json=doc)
    assert resp.status_code == 201, resp.text
    assert resp.json()["builtin"] is False
    robots = {r["name"]: r for r in client.get("/api/robots").json()["items"]}
    assert robots["go2"]["paper_tracking_error_m"] == 0.52
    assert "wheelie" in robots


def test_missing_or_wrong_token_is_401_and_writes_nothing(token_client: TestClient) -> None:
    body = _adapt()
    assert token_client.post("/api/jobs", json=body).status_code == 401
    bad = {"Authorization": "Bearer nope"}
    assert token_client.post("/api/jobs", json=body, headers=bad).status_code == 401
    assert token_client.post("/api/jobs/x/cancel", headers=bad).status_code == 401
    assert _total(token_client) == 0
    assert token_client.get("/api/jobs").status_code == 200  # reads need no token


needs_adapt = pytest.mark.skipif(importlib.util.find_spec("cenav.rl.adapt") is None,
                                 reason="cenav.rl.adapt not built")


@needs_adapt
def test_good_token_submits_and_repeated_idempotency_key_returns_the_same_job(
    token_client: TestClient,
) -> None:
    headers = {"Authorization": "Bearer s3cret", "Idempotency-Key": "abc-1"}
    first = token_client.post("/api/jobs", json=_adapt(), headers=headers)
    again = token_client.post("/api/jobs", json=_adapt(), headers=headers)
    assert first.status_code == 201, first.text
    assert again.status_code == 200
    assert again.json()["id"] == first.json()["id"]
    assert first.json()["state"] == "queued"
    assert _total(token_client) == 1


@needs_adapt
def test_an_idempotency_key_reused_for_another_request_is_a_422_on_the_header_and_nothing_is_written(
    token_client: TestClient,
) -> None:
    headers = {"Authorization": "Bearer s3cret", "Idempotency-Key": "abc-2"}
    first = token_client.post("/api/jobs", json=_adapt(), headers=headers)
    other = token_client.post("/api/jobs", json=_adapt(seed=3), headers=headers)
    assert first.status_code == 201, first.text
    assert other.status_code == 422, other.text
    (detail,) = other.json()["detail"]
    assert detail["loc"] == ["header", "idempotency-key"]
    assert f"was used for job {first.json()['id']} with another request" in detail["msg"]
    assert _total(token_client) == 1


@needs_adapt
def test_guided_adapt_uses_the_shipped_expert_and_chains_a_pretrain_only_without_one(client: TestClient) -> None:
    from cenav.models.shipped import find_shipped
    from server.db.models import Expert

    if importlib.util.find_spec("cenav.expert.pretrain") is None:
        resp = client.post("/api/jobs", json=_adapt(variant="cenav"))
        assert resp.status_code == 422 and "job kind 'pretrain' is not available" in resp.text
        assert _total(client) == 0
        return
    if find_shipped("ge-velflow") is not None:  # a fresh clone: trained once, reused (paper §3.2)
        resp = client.post("/api/jobs", json=_adapt(variant="cenav"))
        assert resp.status_code == 201, resp.text
        job = resp.json()
        store = client.app.state.store
        assert job["depends_on"] == [] and store.get_job(job["id"]).inputs == {"expert_id": "ge-velflow"}
        assert _total(client) == 1
        with store.writing.begin() as s:  # as on a service whose shipped experts were removed
            s.delete(s.get(Expert, "ge-velflow"))
    resp = client.post("/api/jobs", json=_adapt(variant="cenav", seed=1))
    assert resp.status_code == 201, resp.text
    job = resp.json()
    assert len(job["depends_on"]) == 1
    dep = client.get(f"/api/jobs/{job['depends_on'][0]}").json()
    assert dep["kind"] == "pretrain" and dep["spec"]["expert"] == "velflow"


@pytest.mark.parametrize(("variant", "says"), [
    ("regr-rl", "variant 'regr-rl' needs a regression expert; 'ge-velflow' is a velflow expert"),
    ("pure-rl", "variant 'pure-rl' is trained without an expert; leave 'expert' out"),
])
def test_an_adapt_given_an_expert_its_variant_cannot_use_is_a_422_on_expert(
        client: TestClient, variant: str, says: str) -> None:
    """Before, the job was queued (201) and its worker failed it, or, without an expert in the
    variant, the expert was recorded in its inputs and silently unused."""
    resp = client.post("/api/jobs", json=_adapt(variant=variant, expert="ge-velflow"))
    assert resp.status_code == 422, resp.text
    (detail,) = resp.json()["detail"]
    assert detail["loc"][-1] == "expert" and says in detail["msg"], detail
    assert _total(client) == 0


def test_unknown_job_is_404_and_retry_of_a_queued_job_is_409(client: TestClient) -> None:
    assert client.get("/api/jobs/j-nothere").status_code == 404
    assert client.post("/api/jobs/j-nothere/cancel").status_code == 404
    if importlib.util.find_spec("cenav.rl.adapt") is not None:
        job = client.post("/api/jobs", json=_adapt()).json()
        assert client.post(f"/api/jobs/{job['id']}/retry").status_code == 409
        cancelled = client.post(f"/api/jobs/{job['id']}/cancel").json()
        assert cancelled["state"] == "cancelled"  # never dispatched: cancelled at once
        retried = client.post(f"/api/jobs/{job['id']}/retry")
        assert retried.status_code == 201 and retried.json()["retry_of"] == job["id"]


def test_a_job_is_retried_once_at_a_time(client: TestClient) -> None:
    if importlib.util.find_spec("cenav.rl.adapt") is None:
        pytest.skip("cenav.rl.adapt not built")
    job = client.post("/api/jobs", json=_adapt()).json()
    client.post(f"/api/jobs/{job['id']}/cancel")
    first = client.post(f"/api/jobs/{job['id']}/retry")
    assert first.status_code == 201
    again = client.post(f"/api/jobs/{job['id']}/retry")  # both would continue from one checkpoint
    assert again.status_code == 409
    assert f"already being retried as '{first.json()['id']}' (queued)" in again.json()["detail"]
    assert _total(client) == 2
    client.post(f"/api/jobs/{first.json()['id']}/cancel")
    second = client.post(f"/api/jobs/{first.json()['id']}/retry")  # the retry of the retry
    assert second.status_code == 201
    again = client.post(f"/api/jobs/{job['id']}/retry")  # the chain already runs on
    assert again.status_code == 409 and f"'{second.json()['id']}' (queued)" in again.json()["detail"]
    client.post(f"/api/jobs/{second.json()['id']}/cancel")
    assert client.post(f"/api/jobs/{job['id']}/retry").status_code == 201  # nothing runs on: once more


def test_an_adapt_cancelled_before_its_first_checkpoint_is_refused_as_a_policy(client: TestClient) -> None:
    if importlib.util.find_spec("cenav.rl.adapt") is None:
        pytest.skip("cenav.rl.adapt not built")
    job = client.post("/api/jobs", json=_adapt()).json()
    assert client.post(f"/api/jobs/{job['id']}/cancel").json()["state"] == "cancelled"
    body = {"kind": "evaluate", "spec": {"robot": "go2", "policy": job["id"], "suite": "smoke"}}
    resp = client.post("/api/jobs", json=body)
    assert resp.status_code == 422
    assert f"job '{job['id']}' ended cancelled and left no checkpoint" in resp.text


def test_results_table_lists_the_paper_rows_with_paper_values(client: TestClient) -> None:
    table = client.get("/api/results", params={"table": "main"}).json()
    assert table["columns"] == ["msr", "mspl", "ett_h"]
    ours = next(r for r in table["rows"] if r["method"] == "Ours")
    assert ours["cells"]["msr"] == {"value": None, "paper": 0.8575, "job_id": None, "state": None, "n": 0,
                                    "std": None, "job_ids": [], "files": []}


def _strict_json(text: str) -> object:
    def refuse(name: str) -> None:
        raise AssertionError(f"the body is not JSON: it holds {name}")

    import json

    return json.loads(text, parse_constant=refuse)


@pytest.mark.parametrize("raw", ["NaN", "Infinity", "-Infinity"])
@pytest.mark.parametrize(
    ("template", "field"),
    [
        ('{"kind":"adapt","spec":{"robot":"go2","minutes":%s}}', "minutes"),
        ('{"kind":"experiment","spec":{"table":"main","minutes":%s}}', "minutes"),
        ('{"kind":"adapt","spec":{"robot":"go2","iterations":%s}}', "iterations"),
        ('{"kind":"evaluate","spec":{"robot":"go2","seed":%s}}', "seed"),
        ('{"kind":"pretrain","spec":{"preset":%s}}', "preset"),
        ('{"kind":"adapt","spec":{"robot":"go2","minutes":1},"submitted_by":%s}', "submitted_by"),
    ],
)
def test_non_finite_numbers_are_a_422_in_valid_json_naming_the_field(
    client: TestClient, raw: str, template: str, field: str
) -> None:
    resp = client.post("/api/jobs", content=template % raw, headers={"content-type": "application/json"})
    assert resp.status_code == 422, resp.text
    body = _strict_json(resp.text)
    assert any(field in ".".join(map(str, d["loc"])) for d in body["detail"]), body  # type: ignore[index]
    assert _total(client) == 0


def test_a_non_finite_minutes_is_refused_as_not_finite(client: TestClient) -> None:
    resp = client.post("/api/jobs", content='{"kind":"adapt","spec":{"robot":"go2","minutes":NaN}}',
                       headers={"content-type": "application/json"})
    assert resp.status_code == 422
    assert "finite" in resp.text, resp.text


@pytest.mark.parametrize("name", ["a" * 300, "b/" + "c" * 256, "x/" * 600, "%00"])
def test_an_impossible_artifact_name_is_a_clean_404(client: TestClient, name: str) -> None:
    from server.db.store import JobDraft

    store = client.app.state.store  # type: ignore[attr-defined]
    (job,) = store.create_jobs([JobDraft(kind="evaluate", spec={})])
    resp = client.get(f"/api/jobs/{job.id}/artifacts/{name}")
    assert resp.status_code == 404, resp.text
    assert "no file" in resp.json()["detail"] and len(resp.json()["detail"]) < 200


def _posted(client: TestClient, spec: dict) -> dict:
    resp = client.post("/api/jobs", json={"kind": "adapt", "spec": spec})
    assert resp.status_code == 201, resp.text
    return resp.json()


def test_an_adapt_job_holds_as_many_ray_cpus_as_its_threads(client: TestClient) -> None:
    from server.dispatcher import job_resources

    store = client.app.state.store
    one = _posted(client, {"robot": "go2", "variant": "pure-rl", "iterations": 1})
    two = _posted(client, {"robot": "go2", "variant": "pure-rl", "iterations": 1, "threads": 2})
    assert one["spec"]["threads"] == 1
    assert job_resources(store.get_job(one["id"]))["num_cpus"] == 1.0
    assert job_resources(store.get_job(two["id"]))["num_cpus"] == 2.0
    resp = client.post("/api/jobs", json={"kind": "adapt", "spec": {"robot": "go2", "iterations": 1, "threads": 0}})
    assert resp.status_code == 422 and "threads" in resp.text


def test_a_pretrain_job_holds_as_many_ray_cpus_as_its_threads(client: TestClient) -> None:
    from server.dispatcher import job_resources

    store = client.app.state.store
    jobs = [client.post("/api/jobs", json={"kind": "pretrain", "spec": {"preset": "tiny", **extra}}).json()
            for extra in ({}, {"threads": 2})]
    assert [job["spec"]["threads"] for job in jobs] == [1, 2]
    assert [job_resources(store.get_job(job["id"]))["num_cpus"] for job in jobs] == [1.0, 2.0]
    resp = client.post("/api/jobs", json={"kind": "pretrain", "spec": {"preset": "tiny", "threads": 0}})
    assert resp.status_code == 422 and "threads" in resp.text


def test_an_adapt_without_validation_is_null_or_empty_and_the_default_is_quick_every_50(client: TestClient) -> None:
    assert {k: _posted(client, {"robot": "go2", "variant": "pure-rl", "iterations": 1})["spec"][k]
            for k in ("validation_suite", "validation_every")} == {"validation_suite": "quick", "validation_every": 50}
    for none in (None, ""):
        spec = _posted(client, {"robot": "go2", "variant": "pure-rl", "iterations": 1, "validation_suite": none,
                                "validation_every": 0})["spec"]
        assert spec["validation_suite"] is None and spec["validation_every"] == 0


def test_a_large_refused_input_is_summarised_not_echoed(client: TestClient) -> None:
    boxes = [[1.0, 1.0, 0.2, 0.2, 0.0]] * 20_000  # over the world's box limit
    spec = {"robot": "go2", "world": {"extent": [10.0, 10.0], "boxes": boxes},
            "pairs": [{"start": [0.5, 0.5], "goal": [9.5, 9.5]}]}
    resp = client.post("/api/jobs", json={"kind": "evaluate", "spec": spec})
    assert resp.status_code == 422
    assert len(resp.content) < 5_000, len(resp.content)  # was 320 KB: the whole list echoed back
    inputs = [d.get("input") for d in resp.json()["detail"]]
    assert any(isinstance(i, str) and i.startswith("<a list of 20000 items") for i in inputs), inputs
    assert _total(client) == 0


def test_a_form_encoded_body_is_a_422_that_says_the_body_must_be_json(client: TestClient) -> None:
    resp = client.post("/api/jobs", data={"kind": "evaluate"})  # curl -d's default encoding
    assert resp.status_code == 422
    (detail,) = resp.json()["detail"]
    assert "the body must be JSON, sent as Content-Type: application/json" in detail["msg"]
    assert "application/x-www-form-urlencoded" in detail["msg"]


@pytest.mark.parametrize(("content", "says"), [
    (b'{"kind": "evaluate", "spec": {"seed": ' + b"9" * 5000 + b"}}", "an integer of more than 4300 digits"),
    (b'{"kind": "evaluate", "spec": {"robot": "\xff"}}', "it is not UTF-8 text"),
])
def test_a_body_json_loads_refuses_is_a_422_that_says_why(client: TestClient, content: bytes, says: str) -> None:
    resp = client.post("/api/jobs", content=content, headers={"Content-Type": "application/json"})
    assert resp.status_code == 422, resp.text  # FastAPI's own answer: 400 "error parsing the body"
    (detail,) = resp.json()["detail"]
    assert detail["loc"] == ["body"] and says in detail["msg"], detail
    assert _total(client) == 0


@pytest.mark.parametrize("robot", ["go2", "wide"])  # built in, and a robot only the service knows
def test_a_user_world_pair_inside_a_box_or_outside_the_world_is_refused_at_submission(
    client: TestClient, robot: str
) -> None:
    """REST checks placement for the robot's own disc, as the CLI does locally; before, the
    job was queued and its worker failed it. A wider robot's disc touches a box that a
    narrower one clears."""
    wide = {"name": "wide", "radius": 0.6, "limits": {"vx": 1.0, "vy": 0.5, "vyaw": 1.0}}
    assert client.post("/api/robots", json=wide).status_code == 201
    world = {"extent": [10.0, 6.0], "boxes": [[5.0, 3.0, 0.5, 0.5, 0.0]]}
    fine = {"start": [1.0, 1.0], "goal": [9.0, 1.0]}
    near = {"start": [1.0, 3.0], "goal": [5.0, 3.9]}  # goal 0.4 m above the box: clear for 0.25 m, not 0.6 m
    bad = [fine, {"start": [5.0, 3.2], "goal": [9.0, 3.0]}, {"start": [1.0, 1.0], "goal": [11.0, 1.0]}, near]
    resp = client.post("/api/jobs", json={"kind": "evaluate",
                                          "spec": {"robot": robot, "policy": "dwa", "world": world, "pairs": bad}})
    assert resp.status_code == 422, resp.text
    (detail,) = resp.json()["detail"]
    assert detail["loc"] == ["body", "spec", "pairs"]
    radius = {"go2": 0.25, "wide": 0.6}[robot]
    assert detail["msg"].startswith(f"{2 if robot == 'go2' else 3} start-goal pair(s) refused for a robot of "
                                    f"radius {radius:.2f} m: pair 1: start (5.00, 3.20) is inside an obstacle; "
                                    "pair 2: goal (11.00, 1.00) lies outside the world [0, 10] x [0, 6]"), detail
    assert ("pair 3: goal (5.00, 3.90) is inside an obstacle" in detail["msg"]) == (robot == "wide")
    assert _total(client) == 0
    ok = client.post("/api/jobs", json={"kind": "evaluate",
                                        "spec": {"robot": robot, "policy": "dwa", "world": world, "pairs": [fine]}})
    assert ok.status_code == 201, ok.text


@pytest.mark.parametrize(("world", "says"), [
    ({"extent": [200.0, 60.0], "boxes": [[50.0, 50.0, 1.0, 1.0, 0.0]]},
     "the box world is 200 m x 60 m = 12,000 m^2; the largest world is 10,000 m^2"),
    ({"grid": [[0] * 20] * 20, "resolution": 10.0}, "the grid world is 200 m x 200 m = 40,000 m^2"),
])
def test_a_world_too_large_to_search_is_a_422_on_world_in_a_small_body(
        client: TestClient, world: dict[str, object], says: str) -> None:
    """A 200-byte body once asked the API for gigabytes: a 10 km x 10 km world (its spatial
    index of 10^8 cells of 1 m) took 24 GB and was killed for memory; its worker would have
    searched 4 * 10^10 path cells. Worlds just over the cap are tried here."""
    pairs = [{"start": [1.0, 1.0], "goal": [9.0, 9.0]}]
    resp = client.post("/api/jobs", json={"kind": "evaluate", "spec": {"robot": "go2", "world": world, "pairs": pairs}})
    assert resp.status_code == 422, resp.text
    assert any("world" in d["loc"] and says in d["msg"] for d in resp.json()["detail"]), resp.text
    assert _total(client) == 0


def test_a_body_over_the_cap_is_a_413_before_it_is_read(client: TestClient) -> None:
    from server.api.body_limit import MAX_BODY_BYTES

    grid = "[" + ",".join(["[" + ",".join("0" * 3000) + "]"] * 3000) + "]"  # 3000 x 3000: 18 MB of JSON
    body = '{"kind": "evaluate", "spec": {"robot": "go2", "world": {"grid": ' + grid + \
        ', "resolution": 0.1}, "pairs": [{"start": [1, 1], "goal": [2, 2]}]}}'
    assert len(body) > MAX_BODY_BYTES
    resp = client.post("/api/jobs", content=body, headers={"Content-Type": "application/json"})
    assert resp.status_code == 413 and "larger than 16 MiB" in resp.json()["detail"]

    def chunks():  # no Content-Length: refused once the cap is passed
        for i in range(0, len(body), 1 << 20):
            yield body[i:i + (1 << 20)].encode()

    resp = client.post("/api/jobs", content=chunks(), headers={"Content-Type": "application/json"})
    assert resp.status_code == 413
    assert _total(client) == 0


def test_a_large_refused_grid_under_the_cap_is_summarised() -> None:
    """The 422 of a 2000 x 2000 grid (8 MB, under the cap) names the field and echoes no
    grid: the error list is summarised before it is encoded (encoding a 9 M-cell grid
    held the event loop for 30 s)."""
    from server.api.errors import _echo

    big = [[0] * 2000 for _ in range(2000)]
    assert _echo(big) == "<a list of 2000 items: too large to echo>"
    assert _echo([[0, 1], [1, 0]]) == [[0, 1], [1, 0]]
    assert _echo(float("nan")) != _echo  # a scalar stays itself (made JSON-safe later)


def test_the_history_says_its_times_are_utc_as_the_job_does(client: TestClient) -> None:
    job = client.post("/api/jobs", json=_adapt()).json()
    client.post(f"/api/jobs/{job['id']}/cancel")
    items = client.get(f"/api/jobs/{job['id']}/history").json()["items"]
    assert [i["state"] for i in items] == ["queued", "cancelled"], items
    assert all(i["at"].endswith("Z") for i in items) and job["created_at"].endswith("Z"), items  # not local time


def test_a_job_list_leaves_out_a_long_world_that_the_job_itself_keeps(client: TestClient) -> None:
    boxes = [[1.0 + 0.01 * i, 1.0, 0.2, 0.2, 0.0] for i in range(400)]  # about 12 KB of JSON
    spec = {"robot": "go2", "world": {"extent": [10.0, 10.0], "boxes": boxes},
            "pairs": [{"start": [0.5, 0.5], "goal": [9.5, 9.5]}]}
    resp = client.post("/api/jobs", json={"kind": "evaluate", "spec": spec})
    assert resp.status_code == 201, resp.text
    full = client.get(f"/api/jobs/{resp.json()['id']}").json()["spec"]
    assert full["world"]["boxes"] == boxes
    (listed,) = client.get("/api/jobs").json()["items"]
    size = len(json.dumps(full["world"]))
    assert size > 4096 and listed["spec"]["world"] == {"elided_bytes": size}
    assert listed["spec"]["pairs"] == full["pairs"] and listed["spec"]["robot"] == "go2"  # short values stay
