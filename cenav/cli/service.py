"""`cenav-cli` commands for the service: up, submit, jobs, show, logs, wait, cancel, retry
(`results` lives in `cenav.cli.results`).

A REST client (httpx) of docs/API.md; `--server` (default `$CENAV_SERVER`, else
http://127.0.0.1:`$CENAV_PORT`, the port `up` serves on; 8765 when unset), bearer token from
`$CENAV_API_TOKEN`, `--json` on every command. Choices in the help come from
`cenav.vocabulary`. `up` starts `python -m server.launch` as a subprocess: the library never
imports the service.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Annotated, Any

import httpx
import typer

from cenav import vocabulary as vocab
from cenav.cli.adapt import ValidationEveryOpt, ValidationSuiteOpt
from cenav.cli.output import emit_json
from cenav.errors import CENavError, ConfigError

__all__ = ["ServiceError", "experiment_spec", "register"]

DEFAULT_PORT = 8765  # the service's default port (server.settings.Settings.port)
DEFAULT_SERVER = f"http://127.0.0.1:{DEFAULT_PORT}"
_FINAL = frozenset(vocab.FINAL_STATES)
# [s] `up`: after Ctrl-C, the launcher's group is killed if still running; longer than the
# dispatcher's wait for running jobs to checkpoint (server.dispatcher, shutdown_grace_s = 30 s)
_STOP_TIMEOUT_S = 60.0

ServerOpt = Annotated[str | None, typer.Option("--server", help="API URL (default $CENAV_SERVER, else "
                                                                 "http://127.0.0.1:$CENAV_PORT, "
                                                                 f"port {DEFAULT_PORT} when unset)")]
JsonOpt = Annotated[bool, typer.Option("--json", help="print JSON")]


class ServiceError(CENavError):
    """The service refused a request or could not be reached."""


def default_server() -> str:
    """The API URL when no --server is given: `$CENAV_SERVER`, else loopback at `$CENAV_PORT`
    (the port `cenav-cli up` and the service read), else DEFAULT_SERVER."""
    if os.environ.get("CENAV_SERVER"):
        return os.environ["CENAV_SERVER"]
    raw = os.environ.get("CENAV_PORT", "").strip()
    if not raw:
        return DEFAULT_SERVER
    try:
        port = int(raw)
    except ValueError:
        port = -1
    if not 0 < port < 65536:
        raise ServiceError(f"CENAV_PORT must be a port number in 1..65535, got {raw!r}")
    return f"http://127.0.0.1:{port}"


def _base(server: str | None) -> str:
    return (server or default_server()).rstrip("/")


def _headers() -> dict[str, str]:
    token = os.environ.get("CENAV_API_TOKEN")
    return {"Authorization": f"Bearer {token}"} if token else {}


def _detail(resp: httpx.Response) -> str:
    try:
        detail = resp.json().get("detail")
    except ValueError:
        return resp.text[:300]
    if isinstance(detail, list):
        return "; ".join(f"{'.'.join(str(p) for p in d.get('loc', []))}: {d.get('msg')}" for d in detail)
    return str(detail)


def _request(method: str, server: str | None, path: str, **kwargs: Any) -> Any:
    url = f"{_base(server)}{path}"
    try:
        resp = httpx.request(method, url, headers={**_headers(), **kwargs.pop("headers", {})},
                             timeout=30.0, **kwargs)
    except httpx.HTTPError as exc:
        raise ServiceError(f"cannot reach the service at {_base(server)} ({exc}); start it with "
                           "`cenav-cli up`") from exc
    if resp.status_code >= 400:
        raise ServiceError(f"{resp.status_code}: {_detail(resp)}")
    return resp.json()


def _sse(server: str | None, path: str) -> Iterator[tuple[str, Any]]:
    """(event, data) pairs of a server-sent-events stream."""
    event = "message"
    try:
        with httpx.stream("GET", f"{_base(server)}{path}", headers=_headers(), timeout=None) as resp:
            if resp.status_code >= 400:
                resp.read()
                raise ServiceError(f"{resp.status_code}: {_detail(resp)}")
            for line in resp.iter_lines():
                if line.startswith("event:"):
                    event = line[6:].strip()
                elif line.startswith("data:"):
                    yield event, json.loads(line[5:].strip())
                    event = "message"
    except httpx.HTTPError as exc:
        raise ServiceError(f"stream from {_base(server)} broke: {exc}") from exc


def _short(value: Any, limit: int = 40) -> str:
    """A spec value for one line: an uploaded world or CSV log is cut to `limit` characters."""
    text = str(value)
    return text if len(text) <= limit else f"{text[:limit]}…({len(text)} chars)"


def _job_line(job: dict[str, Any]) -> str:
    spec = dict(job.get("spec", {}))
    if spec.get("world") is not None:  # a user world, not the suite its spec keeps as a default
        spec.pop("suite", None)
        pairs = spec.pop("pairs", None)  # a list, or {"elided_bytes": n} in a job list
        spec["world"] = f"user world ({len(pairs)} pairs)" if isinstance(pairs, list) else "user world"
    what = " ".join(f"{k}={_short(v)}" for k, v in spec.items() if v is not None)
    return f"{job['id']}  {job['kind']:<10} {job['state']:<9} {100 * job['progress']:5.1f}%  {what}"


def _print_job(job: dict[str, Any], as_json: bool) -> None:
    if as_json:
        emit_json(job)
        return
    typer.echo(_job_line(job))
    for key in ("message", "error", "mlflow_url"):
        if job.get(key):
            typer.echo(f"  {key}: {job[key]}")
    if job.get("depends_on"):
        typer.echo(f"  depends_on: {', '.join(job['depends_on'])}")
    if job.get("metrics"):
        typer.echo("  metrics: " + ", ".join(f"{k}={v:.4g}" for k, v in sorted(job["metrics"].items())
                                             if isinstance(v, int | float)))


def _submit(kind: str, spec: dict[str, Any], server: str | None, as_json: bool, key: str | None,
            wait: bool) -> None:
    headers = {"Idempotency-Key": key} if key else {}
    job = _request("POST", server, "/api/jobs", json={"kind": kind, "spec": spec,
                                                      "submitted_by": os.environ.get("USER")},
                   headers=headers)
    if wait:
        _wait(job["id"], server, as_json)
        return
    _print_job(job, as_json)


def _wait(job_id: str, server: str | None, as_json: bool, timeout: float | None = None) -> None:
    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

    deadline = None if timeout is None else time.monotonic() + timeout
    job = _request("GET", server, f"/api/jobs/{job_id}")
    show_bar = not as_json and sys.stderr.isatty()
    with Progress(TextColumn("{task.description}"), BarColumn(), TextColumn("{task.percentage:>5.1f}%"),
                  TimeElapsedColumn(), transient=False, disable=not show_bar) as bar:
        task = bar.add_task(job_id, total=1.0)
        while job["state"] not in _FINAL:
            if deadline is not None and time.monotonic() > deadline:
                raise ServiceError(f"job {job_id} still {job['state']} after {timeout:.0f} s")
            bar.update(task, completed=job["progress"], description=f"{job_id} {job['state']} "
                                                                    f"{job.get('message', '')[:40]}")
            time.sleep(0.5)
            job = _request("GET", server, f"/api/jobs/{job_id}")
        bar.update(task, completed=job["progress"], description=f"{job_id} {job['state']}")
    _print_job(job, as_json)
    if job["state"] != "succeeded":
        raise typer.Exit(1)


submit_app = typer.Typer(help="Submit a job: pretrain | adapt | eval | experiment | sysid.", no_args_is_help=True)
KeyOpt = Annotated[str | None, typer.Option("--idempotency-key", help="repeat-safe submission key")]
WaitOpt = Annotated[bool, typer.Option("--wait", help="wait for the job, with a progress bar")]


@submit_app.command("pretrain")
def submit_pretrain(
    preset: Annotated[str, typer.Option(help=vocab.choices(vocab.PRESETS))] = "quick",
    expert: Annotated[str | None, typer.Option(help=f"{vocab.choices(vocab.EXPERT_KINDS)} (default velflow, "
                                                    "or the baseline's)")] = None,
    baseline: Annotated[str | None, typer.Option(help=f"Table 2 baseline {vocab.choices(vocab.BASELINE_POLICIES)} "
                                                      "instead of a General Expert (needs --robot)")] = None,
    robot: Annotated[str, typer.Option(help="ideal (the 0.2 m agent) or a robot whose tuned DWA makes the data")] = "ideal",
    dataset_pairs: Annotated[int | None, typer.Option("--dataset-pairs", help="pairs to generate "
                                                                               "(default: the preset's)")] = None,
    steps: Annotated[int | None, typer.Option(help="training steps (default: the preset's)")] = None,
    lr: Annotated[float | None, typer.Option(help="Adam learning rate (default 5e-4)")] = None,
    lr_final: Annotated[float | None, typer.Option("--lr-final", help="final fraction of the learning rate "
                                                                      "(default 0.1; 1: constant)")] = None,
    weighting: Annotated[str | None, typer.Option(help=f"{vocab.choices(vocab.WEIGHTINGS)}: what an epoch "
                                                       "visits once (default pairs)")] = None,
    driver: Annotated[str | None, typer.Option(help="expert id that drives while recording, DWA labelling "
                                                    "its states (DAgger); default: DWA drives")] = None,
    init: Annotated[str | None, typer.Option(help="expert id to start training from")] = None,
    threads: Annotated[int, typer.Option(help="torch threads, and the service's CPUs the run holds")] = 1,
    seed: int = 0, server: ServerOpt = None, json_: JsonOpt = False, key: KeyOpt = None,
    wait: WaitOpt = False,
) -> None:
    """Stage 1: DWA dataset + general expert; or, with --baseline bc|dp --robot R, Table 2's
    imitation baseline for R (installed where `submit eval --policy bc --robot R` finds it).
    A DAgger round: `--driver ge-velflow --init ge-velflow --lr 1e-4 --steps 6000`."""
    spec: dict[str, object] = {"preset": preset, "seed": seed, "robot": robot, "threads": threads}
    spec.update({k: v for k, v in (("expert", expert), ("baseline", baseline), ("dataset_pairs", dataset_pairs),
                                   ("steps", steps), ("lr", lr), ("lr_final", lr_final),
                                   ("weighting", weighting), ("driver", driver), ("init", init))
                 if v is not None})
    _submit("pretrain", spec, server, json_, key, wait)


@submit_app.command("adapt")
def submit_adapt(
    robot: Annotated[str, typer.Option(help="robot profile name")],
    variant: Annotated[str, typer.Option(help=vocab.choices(vocab.VARIANTS))] = "cenav",
    expert: Annotated[str | None, typer.Option(help="expert id (default: the variant's shipped ge-<kind>, "
                                                    "else the newest of that kind, else a chained pretrain)")] = None,
    minutes: Annotated[float | None, typer.Option(help="wall-clock budget \\[min]")] = None,
    iterations: Annotated[int | None, typer.Option(help="PPO iterations (instead of --minutes)")] = None,
    seed: int = 0, num_envs: Annotated[int, typer.Option("--num-envs", "--envs", help="parallel envs")] = 1024,
    threads: Annotated[int, typer.Option(help="torch threads, and the service's CPUs the run holds")] = 1,
    validation_suite: ValidationSuiteOpt = "quick",
    validation_every: ValidationEveryOpt = 50,
    server: ServerOpt = None, json_: JsonOpt = False, key: KeyOpt = None, wait: WaitOpt = False,
) -> None:
    """Stage 2: adapt to one robot (60 min unless --minutes/--iterations)."""
    if minutes is None and iterations is None:
        minutes = 60.0
    spec = {"robot": robot, "variant": variant, "expert": expert, "minutes": minutes,
            "iterations": iterations, "seed": seed, "num_envs": num_envs, "threads": threads,
            "validation_suite": validation_suite or None, "validation_every": validation_every}
    _submit("adapt", spec, server, json_, key, wait)


@submit_app.command("eval")
def submit_eval(
    robot: Annotated[str, typer.Option(help="robot profile name; with --engine mujoco: "
                                            f"{vocab.choices(vocab.MUJOCO_ROBOTS)}")],
    policy: Annotated[str, typer.Option(help=vocab.choices([*vocab.POLICIES, "variant", "job id"]))] = "dwa",
    suite: Annotated[str | None, typer.Option(help=f"{vocab.choices(vocab.SUITES)} (default paper; not with "
                                                   "--world)")] = None,
    world: Annotated[Path | None, typer.Option(help="your own world (.json boxes, .png / .npy grid), sent as content")] = None,
    resolution: Annotated[float | None, typer.Option(help="metres per cell of an occupancy-grid --world")] = None,
    pairs: Annotated[Path | None, typer.Option(help='start-goal pairs of --world: JSON [{"start": \\[x, y], "goal": \\[x, y]}, ...]')] = None,
    engine: Annotated[str, typer.Option(help=f"{vocab.choices(vocab.ENGINES)} (mujoco: MuJoCo physics robot)")] = "fast",
    pairs_per_level: Annotated[int | None, typer.Option(
        "--pairs-per-level", help="evaluate only the first N pairs of each suite level")] = None,
    seed: int = 0, server: ServerOpt = None, json_: JsonOpt = False, key: KeyOpt = None,
    wait: WaitOpt = False,
) -> None:
    """Evaluate a policy on a suite, or on your own --world with --pairs (both uploaded);
    --engine mujoco runs the suite on a MuJoCo robot."""
    if world is not None and suite is not None:  # as `cenav-cli eval`
        raise ConfigError("give either --suite or --world (with --pairs), not both")
    if world is None and resolution is not None:
        raise ConfigError("--resolution goes with an occupancy-grid --world (.png / .npy)")
    spec: dict[str, Any] = {"robot": robot, "policy": policy, "seed": seed, "engine": engine}
    if world is None:
        spec["suite"] = suite or "paper"
    if pairs_per_level is not None:
        spec["pairs_per_level"] = pairs_per_level
    if (world is None) != (pairs is None):
        raise ConfigError("--world and --pairs go together")
    if world is not None and pairs is not None:
        from cenav.world.io import world_document

        try:
            spec["pairs"] = json.loads(pairs.read_text())
        except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
            raise ConfigError(f"cannot read pairs file {pairs}: {exc}") from exc
        spec["world"] = world_document(world, resolution)
        _check_user_pairs(robot, world, pairs, resolution)
    _submit("evaluate", spec, server, json_, key, wait)


def _check_user_pairs(robot: str, world: Path, pairs: Path, resolution: float | None) -> None:
    """Refuse, before submitting, the pairs of a user world that the worker would refuse
    (outside the world, inside an obstacle, no collision-free path for the robot's disc:
    `cenav.eval.user_suite.load_user_suite`), for a built-in robot: the one robot of that
    name here and on the service. Any other name is the service's robot, whatever the local
    store holds under it (a local `widebot` of 0.5 m refused pairs that the service's 0.4 m
    one drives): the service refuses misplaced pairs at submission and its worker the pairs
    with no path (the job fails naming them)."""
    from cenav.embodiments.profiles import builtin_profiles

    profile = builtin_profiles().get(robot)
    if profile is None:
        return
    radius = profile.radius
    from cenav.eval.user_suite import load_user_suite

    load_user_suite(world, pairs, radius, resolution)


@submit_app.command("sysid")
def submit_sysid(
    name: Annotated[str, typer.Option(help="name of the identified robot profile")],
    mujoco: Annotated[str | None, typer.Option(
        help=f"record the log from this MuJoCo robot: {vocab.choices(vocab.MUJOCO_ROBOTS)}")] = None,
    duration: Annotated[float, typer.Option(help="with --mujoco: seconds of commands to record")] = 300.0,
    csv: Annotated[Path | None, typer.Option(
        help="your command/odometry CSV log (timestamp, cmd_vx, cmd_vy, cmd_vyaw, x, y, yaw), sent as content")] = None,
    like: Annotated[str | None, typer.Option(help="with --csv: robot whose limits and radius the log's robot has")] = None,
    register: Annotated[bool, typer.Option("--register", help="add the identified profile as robot NAME")] = False,
    trials: Annotated[int, typer.Option(help="tracking-protocol trials of the identified plant")] = 256,
    source_trials: Annotated[int, typer.Option(help="tracking-protocol trials of the MuJoCo robot")] = 8,
    seed: int = 0, server: ServerOpt = None, json_: JsonOpt = False, key: KeyOpt = None, wait: WaitOpt = False,
) -> None:
    """System identification on the service (as `cenav-cli sysid`): the profile is an
    artifact of the job; --register adds it as a robot for later jobs."""
    if (csv is None) == (mujoco is None):
        raise ConfigError("give exactly one of --csv FILE or --mujoco ROBOT")
    spec: dict[str, Any] = {"name": name, "register_robot": register, "trials": trials,
                            "source_trials": source_trials, "seed": seed}
    if mujoco is not None:
        spec |= {"mujoco": mujoco, "duration": duration}
    else:
        assert csv is not None
        if like is None:
            raise ConfigError("--csv needs --like ROBOT (the robot's limits and radius)")
        try:
            spec |= {"csv": csv.read_text(), "like": like}
        except (OSError, UnicodeDecodeError) as exc:
            raise ConfigError(f"cannot read CSV log {csv}: {exc}") from exc
    _submit("sysid", spec, server, json_, key, wait)


def experiment_spec(table: str | None, table_opt: str | None, robot: str, minutes: float,
                    results_dir: str | None, seeds: str | None, rows: str | None,
                    num_envs: int | None) -> dict[str, Any]:
    """The experiment spec of `submit experiment`'s options: TABLE or --table, --seeds
    "0,1,2" (integers), --rows "CE-Nav,CE-Nav pure-rl" (row labels, comma-separated). Only
    the syntax is checked here; ranges and row labels are the service's (422 naming the field).
    Raises ConfigError for a missing or doubled table, a seed that is not a whole number
    >= 0, an empty list item, or a --results-dir that is absolute or holds '..'."""
    if table is not None and table_opt is not None and table != table_opt:
        raise ConfigError(f"give the table once: TABLE {table!r} and --table {table_opt!r} differ")
    chosen = table if table is not None else table_opt
    if chosen is None:
        raise ConfigError(f"give the table: TABLE or --table ({vocab.choices(vocab.TABLES)})")
    spec: dict[str, Any] = {"table": chosen, "robot": robot, "minutes": minutes}
    if results_dir is not None:
        if Path(results_dir).is_absolute() or ".." in Path(results_dir).parts or not results_dir.strip():
            raise ConfigError(f"--results-dir {results_dir!r}: give a folder relative to the service's working "
                              "directory, without '..' (e.g. results)")
        spec["results_dir"] = results_dir
    if seeds is not None:
        items = [s.strip() for s in seeds.split(",")]
        if not all(s.isascii() and s.isdigit() for s in items):  # "-1" too: seeds are >= 0
            raise ConfigError(f"--seeds must be comma-separated integers such as 0,1,2, got {seeds!r}")
        spec["seeds"] = [int(s) for s in items]
    if rows is not None:
        labels = [r.strip() for r in rows.split(",")]
        if any(not r for r in labels):
            raise ConfigError(f"--rows must be comma-separated row labels such as \"CE-Nav,CE-Nav pure-rl\", "
                              f"got {rows!r}")
        spec["rows"] = labels
    if num_envs is not None:
        spec["num_envs"] = num_envs
    return spec


@submit_app.command("experiment")
def submit_experiment(
    table: Annotated[str | None, typer.Argument(help=f"{vocab.choices(vocab.TABLES)} (or --table)")] = None,
    table_opt: Annotated[str | None, typer.Option("--table", help=vocab.choices(vocab.TABLES))] = None,
    robot: str = "go2", minutes: Annotated[float, typer.Option(help="adapt budget per run \\[min]")] = 60.0,
    results_dir: Annotated[str | None, typer.Option(
        "--results-dir", help="write a results file per finished row into this folder (relative to "
                              "the service's working directory); cells a file there holds are not "
                              "run again")] = None,
    seeds: Annotated[str | None, typer.Option(
        help="comma-separated seeds, one run of every row each (default 0), e.g. 0,1,2")] = None,
    rows: Annotated[str | None, typer.Option(
        help='comma-separated row labels of the table to run (default all), e.g. "CE-Nav,CE-Nav pure-rl"')] = None,
    num_envs: Annotated[int | None, typer.Option("--num-envs", "--envs", help="parallel envs of each adapt run "
                                                                    "(default 1024)")] = None,
    server: ServerOpt = None, json_: JsonOpt = False, key: KeyOpt = None, wait: WaitOpt = False,
) -> None:
    """A paper table as a DAG of jobs: each row once per seed."""
    spec = experiment_spec(table, table_opt, robot, minutes, results_dir, seeds, rows, num_envs)
    _submit("experiment", spec, server, json_, key, wait)


def _kill_tree_groups(pid: int) -> None:
    """SIGKILL the process group of `pid` and every group of its descendants (from /proc).
    MLflow runs in a session of its own (the launcher stops its group cleanly), so killing
    the launcher's group alone left it holding its port, and the next `up` refused to start."""
    parent: dict[int, int] = {}
    group: dict[int, int] = {}
    for entry in Path("/proc").iterdir() if Path("/proc").is_dir() else ():
        if entry.name.isdigit():
            try:
                fields = (entry / "stat").read_text().rsplit(")", 1)[1].split()
            except OSError:
                continue
            parent[int(entry.name)], group[int(entry.name)] = int(fields[1]), int(fields[2])
    below, todo = {pid}, [pid]
    while todo:
        current = todo.pop()
        children = [p for p, pp in parent.items() if pp == current and p not in below]
        below.update(children)
        todo += children
    for pgid in ({group.get(p, p) for p in below} | {pid}) - {os.getpgrp()}:
        try:
            os.killpg(pgid, signal.SIGKILL)
        except (ProcessLookupError, PermissionError):
            pass


def up(
    host: Annotated[str | None, typer.Option(help="bind address (default 127.0.0.1)")] = None,
    port: Annotated[int | None, typer.Option(help="API port (default 8765)")] = None,
    data_dir: Annotated[str | None, typer.Option("--data-dir", help="state folder (default ./.cenav)")] = None,
) -> None:
    """Start the embedded stack (API + dashboard, MLflow, Ray, viewer); Ctrl-C stops it."""
    env = dict(os.environ)
    for name, value in (("CENAV_HOST", host), ("CENAV_PORT", port), ("CENAV_DATA_DIR", data_dir)):
        if value is not None:
            env[name] = str(value)
    # own session: a terminal's Ctrl-C reaches this process only, which forwards exactly one
    # SIGINT (a second one would cut the launcher's clean-up short)
    proc = subprocess.Popen([sys.executable, "-m", "server.launch"], env=env, start_new_session=True)

    asked: list[float] = []  # when the first stop signal came

    def forward(signum: int, _frame: object) -> None:
        asked.append(time.monotonic())
        if len(asked) == 1 and proc.poll() is None:  # once: running jobs are checkpointing
            typer.echo("stopping: running jobs write their checkpoints and go back to the queue "
                       f"(they resume on the next `up`); at most {_STOP_TIMEOUT_S:.0f} s", err=True)
            proc.send_signal(signum)

    previous = {s: signal.signal(s, forward) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        while proc.poll() is None:
            if asked and time.monotonic() - asked[0] > _STOP_TIMEOUT_S:  # the launcher hangs: kill its tree
                _kill_tree_groups(proc.pid)
            time.sleep(0.2)
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)
    code = proc.returncode
    raise typer.Exit(0 if code in (0, -signal.SIGINT) else code)


def jobs(
    kind: Annotated[str | None, typer.Option(help=vocab.choices(vocab.JOB_KINDS))] = None,
    robot: str | None = None,
    state: Annotated[str | None, typer.Option(help=vocab.choices(vocab.JOB_STATES))] = None,
    limit: int = 50, offset: int = 0, server: ServerOpt = None, json_: JsonOpt = False,
) -> None:
    """List jobs, newest first."""
    params = {k: v for k, v in {"kind": kind, "robot": robot, "state": state, "limit": limit,
                                "offset": offset}.items() if v is not None}
    page = _request("GET", server, "/api/jobs", params=params)
    if json_:
        emit_json(page)
        return
    for job in page["items"]:
        typer.echo(_job_line(job))
    typer.echo(f"({len(page['items'])} of {page['total']})")


def show(job_id: str, server: ServerOpt = None, json_: JsonOpt = False) -> None:
    """One job in full."""
    _print_job(_request("GET", server, f"/api/jobs/{job_id}"), json_)


def logs(
    job_id: str, follow: Annotated[bool, typer.Option("--follow", "-f", help="stream until the job ends")] = False,
    tail: int = 200, server: ServerOpt = None, json_: JsonOpt = False,
) -> None:
    """The job's log (--follow streams new lines until it ends)."""
    if not follow:
        out = _request("GET", server, f"/api/jobs/{job_id}/logs", params={"tail": tail})
        if json_:
            emit_json(out)
        else:
            for line in out["lines"]:
                typer.echo(line)
        return
    for event, data in _sse(server, f"/api/jobs/{job_id}/events"):
        if event == "log":
            typer.echo(json.dumps(data) if json_ else data["line"])
        elif event == "job" and json_:
            typer.echo(json.dumps({"job": {k: data[k] for k in ("id", "state", "progress")}}))


def wait(
    job_id: str,
    timeout: Annotated[float | None, typer.Option(
        help="give up after this many seconds: exit 2 if the job is still queued or running")] = None,
    server: ServerOpt = None, json_: JsonOpt = False,
) -> None:
    """Wait for a job with a live progress bar; exit 0 if it succeeded, 1 if it failed or
    was cancelled, 2 (one `error:` line) if it is still not done after --timeout seconds."""
    if timeout is not None and not timeout >= 0:  # NaN too
        raise ConfigError(f"--timeout must be >= 0 seconds, got {timeout}")
    _wait(job_id, server, json_, timeout)


def cancel(job_id: str, server: ServerOpt = None, json_: JsonOpt = False) -> None:
    """Cancel a job (a running one stops within seconds, keeping its logs)."""
    before = _request("GET", server, f"/api/jobs/{job_id}")
    job = _request("POST", server, f"/api/jobs/{job_id}/cancel")
    if json_:
        emit_json(job)
        return
    if before["state"] in ("succeeded", "failed", "cancelled"):
        typer.echo(f"job {job_id} had already ended {before['state']}; nothing to cancel")
    elif job["state"] == "cancelled":
        typer.echo(f"cancelled {job_id}")
    else:  # a worker has it: it stops at its next check (`cenav-cli wait` follows it)
        typer.echo(f"cancel requested for {job_id} ({job['state']}); it stops within seconds")


def retry(
    job_id: str,
    fresh: Annotated[bool, typer.Option("--fresh", help="an adapt starts over instead of continuing from "
                                                        "the checkpoint the job left")] = False,
    server: ServerOpt = None, json_: JsonOpt = False,
) -> None:
    """Resubmit a failed or cancelled job; an adapt continues from its last checkpoint."""
    params = {"fresh": "true"} if fresh else {}
    _print_job(_request("POST", server, f"/api/jobs/{job_id}/retry", params=params), json_)


def register(app: typer.Typer) -> None:
    """Add the service commands to `app`."""
    app.command("up")(up)
    app.add_typer(submit_app, name="submit")
    for fn in (jobs, show, logs, wait, cancel, retry):
        app.command(fn.__name__)(fn)
