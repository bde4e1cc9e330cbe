"""server/ stands without workers/: the actor class is injected, experiment tables are
filled by the server, and experiment expansion hands plain child specs to the planner."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from server.db.session import upgrade_schema
from server.db.store import JobDraft, Store
from server.dispatcher import Dispatcher
from server.experiments import ChildRow, expand_experiment
from server.schemas import AdaptSpec, EvaluateSpec, ExperimentSpec

_IMPORT_ALL_OF_SERVER = """
import pkgutil, importlib, sys
import server
names = [m.name for m in pkgutil.walk_packages(server.__path__, "server.")
         if not m.name.startswith("server.migrations")]
for name in names:
    importlib.import_module(name)
print(len(names), sorted(m for m in sys.modules if m == "workers" or m.startswith("workers.")))
"""


def test_importing_every_server_module_imports_nothing_of_workers() -> None:
    out = subprocess.run([sys.executable, "-c", _IMPORT_ALL_OF_SERVER], capture_output=True, text=True,
                         timeout=120, cwd=Path(__file__).resolve().parents[2])
    assert out.returncode == 0, out.stderr[-2000:]
    count, loaded = out.stdout.strip().split(" ", 1)
    assert int(count) >= 10  # the walk found the package (app, dispatcher, planning, routes, ...)
    assert loaded == "[]", f"server/ imported {loaded}"


def test_experiment_expansion_returns_plain_child_specs_one_per_row() -> None:
    rows = expand_experiment(ExperimentSpec(table="main", minutes=0.5))
    assert all(isinstance(r, ChildRow) for r in rows)
    by_method = {r.method: r for r in rows}
    assert by_method["DWA"].adapt is None and by_method["DWA"].evaluate == EvaluateSpec(
        robot="go2", policy="dwa", suite="paper")
    ours = by_method["Ours"]
    assert ours.adapt == AdaptSpec(robot="go2", variant="cenav", minutes=0.5)
    assert ours.evaluate.suite == "paper" and ours.evaluate.robot == "go2"
    cross = expand_experiment(ExperimentSpec(table="cross", minutes=0.5))  # each row on the robot it names
    assert {r.adapt.robot for r in cross if r.adapt} == {"go2", "spot", "magicdog", "h1", "hummingbird"}
    assert all(r.evaluate.robot == r.adapt.robot for r in cross if r.adapt)


class _NoActors:
    """An actor class that must not be used: experiments run no worker."""

    def options(self, **_: object) -> None:
        raise AssertionError("the dispatcher started a worker for an experiment")


def test_the_dispatcher_fills_an_experiment_table_itself_once_its_children_are_final(tmp_path: Path) -> None:
    url = f"sqlite:///{tmp_path / 'jobs.db'}"
    upgrade_schema(url)
    store = Store(url)
    ok, bad = store.create_jobs([JobDraft(kind="evaluate", spec={}, id="j-ok"),
                                 JobDraft(kind="evaluate", spec={}, id="j-bad")])
    store.finish(ok.id, "succeeded", metrics={"msr": 0.5, "mspl": 0.25})
    layout = [{"method": "DWA", "adapt_job": None, "eval_job": ok.id},
              {"method": "BC", "adapt_job": None, "eval_job": bad.id}]
    (exp,) = store.create_jobs([JobDraft(kind="experiment", spec={"table": "main"}, id="j-exp",
                                         depends_on=(ok.id, bad.id), inputs={"layout": layout})])
    dispatcher = Dispatcher(store, _NoActors(), jobs_dir=tmp_path / "jobs", tracking_uri="http://127.0.0.1:9")
    store.mark_dispatched(bad.id, "elsewhere")  # a worker has it (not this dispatcher's: it leaves it alone)
    store.mark_running(bad.id, None)
    dispatcher.tick()
    waiting = store.get_job(exp.id)
    assert waiting is not None and waiting.state == "queued"
    assert (waiting.progress, waiting.message) == (0.5, "1 of 2 runs ended, 1 running")  # what it waits on
    store.set_progress(bad.id, 0.4, "halfway there")
    dispatcher.tick()
    assert store.get_job(exp.id).progress == pytest.approx(0.7)  # type: ignore[union-attr]  # (1 + 0.4) / 2
    store.finish(bad.id, "failed", error="boom")
    dispatcher.tick()
    done = store.get_job(exp.id)
    assert done is not None and done.state == "failed" and "j-bad" in (done.error or "")
    assert (done.message, done.progress) == ("table partly filled", 1.0)  # every run ended
    log = (tmp_path / "jobs" / exp.id / "job.log").read_text().splitlines()  # what `cenav-cli logs` shows
    assert [ln.split(" server.dispatcher: ")[1] for ln in log] == [
        "1 of 2 runs ended, 1 running",
        "table partly filled (failed): child jobs did not succeed: j-bad"]
    table = done.result["table"]
    cells = {r["method"]: r["cells"]["msr"]["value"] for r in table["rows"]}
    assert cells == {"DWA": 0.5, "BC": None}
    assert json.loads((tmp_path / "jobs" / exp.id / "out" / "table.json").read_text()) == table
    assert [a["path"] for a in done.artifacts] == ["table.json"]
