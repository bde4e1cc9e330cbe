"""`cenav-cli` commands: robots (list the profiles; `robots add FILE` registers one),
tracking-error (measure one).

`robots --mujoco` adds the MuJoCo robots (cenav/embodiments/mujoco_plant.py), measured with
the same tracking protocol, as rows marked "mujoco" next to the fast plants' ("fast").

`robots add` validates the file, then registers it with the service (POST /api/robots,
`--server` as for `submit`) or, when no service answers at the default address (or with
`--local`), in the local profile store (cenav/embodiments/user_profiles.py).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any

import httpx
import typer
import yaml
from rich.table import Table

from cenav.cli.checks import check_seed
from cenav.cli.output import emit_json, table_console
from cenav.cli.service import ServerOpt, ServiceError, _base, _detail, _headers
from cenav.errors import ConfigError

if TYPE_CHECKING:  # the embodiments import torch: loaded when a command runs, not with the CLI
    from cenav.embodiments.robot import RobotProfile
    from cenav.embodiments.tracking import TrackingResult

__all__ = ["register"]

JsonFlag = Annotated[bool, typer.Option("--json", help="Print JSON instead of a table.")]


def _axis(value: float | list[float]) -> str:
    """One limit for the table: "1.50" for (-1.5, 1.5), "-0.50..1.00" for a range."""
    if isinstance(value, list):
        return f"{value[0]:.2f}..{value[1]:.2f}"
    return f"{value:.2f}"


def _measured(result: TrackingResult) -> dict[str, Any]:
    """The tracking-protocol columns of one row (fast or MuJoCo robot)."""
    return {
        "tracking_error_m": round(result.error_m, 4),
        "final_error_m": round(result.final_error_m, 4),
        "at_rest_error_m": round(result.rest_error_m, 4),  # a robot that never moves
        "paper_tracking_error_m": result.paper_m,
        "relative_to_paper": (
            None if result.relative_error is None else round(result.relative_error, 4)
        ),
        "num_trials": result.num_trials,
        "seed": result.seed,
    }


def _row(profile: RobotProfile, result: TrackingResult) -> dict[str, Any]:
    return {
        "name": profile.name,
        "engine": "fast",
        "limits": profile.limits.to_document(),  # s for (-s, s), or [min, max]
        "radius_m": profile.radius,
        **_measured(result),
    }


def _mujoco_rows(trials: int, seed: int) -> list[dict[str, Any]]:
    """One row per MuJoCo robot: its tracking error under the same protocol (trials batched
    over MjData envs), or why it is unavailable (the install command)."""
    from cenav.embodiments.mujoco_plant import make_mujoco_plant, mujoco_robots
    from cenav.embodiments.tracking import tracking_error

    if trials < 1:
        raise ConfigError(f"--mujoco-trials must be >= 1, got {trials}")
    rows: list[dict[str, Any]] = []
    for name, robot in mujoco_robots().items():
        if not robot.available:
            rows.append({"name": name, "engine": "mujoco", "where": "built-in", "available": False,
                         "reason": robot.reason})
            continue
        plant = make_mujoco_plant(name, trials, seed=seed)
        result = tracking_error(plant, seed=seed)
        rows.append({
            "name": name,
            "engine": "mujoco",
            "where": "built-in",
            "available": True,
            "limits": plant.limits.to_document(),
            "radius_m": plant.radius,
            **_measured(result),
        })
    return rows


def _table(rows: list[dict[str, Any]], title: str) -> Table:
    from cenav.embodiments.plant import AXIS_NAMES

    table = Table(
        title=title,
        caption="vx, vy in m/s; vyaw in rad/s (s: -s..s); radius and errors in m",
    )
    engines = len({r.get("engine", "fast") for r in rows}) > 1  # the column only when mixed
    table.add_column("robot", no_wrap=True)
    if engines:
        table.add_column("engine", no_wrap=True)
    for col in ("vx", "vy", "vyaw", "radius", "error", "paper", "vs paper"):
        table.add_column(col, justify="right", no_wrap=True)
    for r in rows:
        # a service robot says so (jobs on the service use it); local rows stay as named, so the
        # table fits 80 columns (a shared name gets a note below it)
        name = f"{r['name']} (service)" if r.get("where") == "service" else r["name"]
        first = [name, r["engine"]] if engines else [name]
        if not r.get("available", True):
            table.add_row(*first, f"unavailable: {r['reason']}")
            continue
        paper, rel = r["paper_tracking_error_m"], r["relative_to_paper"]
        table.add_row(
            *first,
            *(_axis(r["limits"][a]) for a in AXIS_NAMES),
            f"{r['radius_m']:.2f}",
            "measuring" if r["tracking_error_m"] is None else f"{r['tracking_error_m']:.3f}",
            "—" if paper is None else f"{paper:.2f}",
            "—" if rel is None else f"{100 * rel:+.1f} %",
        )
    return table


def _rest_notes(rows: list[dict[str, Any]]) -> list[str]:
    """A line for each row whose paper value exceeds the protocol's error of a robot at rest
    (`TrackingResult.rest_error_m`): under-tracking alone cannot reach it."""
    return [
        f"{r['name']}: the paper's {r['paper_tracking_error_m']:.2f} m is above the error of a robot at rest "
        f"({r['at_rest_error_m']:.3f} m): only motion off the commanded path (drift, large heading errors) reaches it"
        for r in rows
        if r.get("paper_tracking_error_m") is not None and "at_rest_error_m" in r
        and r["paper_tracking_error_m"] > r["at_rest_error_m"]
    ]


def robots(
    ctx: typer.Context,
    json_out: JsonFlag = False,
    trials: Annotated[int, typer.Option(help="Trials of the tracking-error protocol.")] = 256,
    seed: Annotated[int, typer.Option(help="Seed of commands and plant noise.")] = 0,
    mujoco: Annotated[bool, typer.Option(
        "--mujoco", help="Also measure the MuJoCo robots (rows marked mujoco; ~10 s each).")] = False,
    mujoco_trials: Annotated[int, typer.Option(
        help="Trials of the protocol per MuJoCo robot (each one physics env).")] = 8,
    server: ServerOpt = None,
    local: Annotated[bool, typer.Option("--local", help="Leave out the robots of the service.")] = False,
) -> None:
    """List the robots: the built-in ones, those of the local store, and those the service
    holds (`robots add` puts a robot in one of the two): limits, radius, measured tracking
    error vs the paper's; with --mujoco also the MuJoCo robots, measured with the same
    protocol."""
    if ctx.invoked_subcommand is not None:
        return
    check_seed(seed)
    from cenav.embodiments.profiles import builtin_profiles
    from cenav.embodiments.tracking import tracking_error
    from cenav.embodiments.user_profiles import find_user_profile, user_profiles

    builtins = builtin_profiles()
    profiles = [(p, "built-in") for p in builtins.values()]
    profiles += [(p, "local") for n in user_profiles() if (p := find_user_profile(n)) is not None]
    rows = [
        _row(p, tracking_error(p, num_trials=trials, seed=seed)) | {"where": where}
        for p, where in profiles  # a few profiles, each batched over trials
    ]
    rows += [] if local else _service_rows(server)
    physical = _mujoco_rows(mujoco_trials, seed) if mujoco else []
    if json_out:
        emit_json({"robots": rows} | ({"mujoco": physical} if mujoco else {}))
        return
    title = "Robots: tracking error vs Table tab:controller_details"
    table_console().print(_table(rows + physical, title))
    for line in _rest_notes(rows + physical) + _clash_notes(rows):
        typer.echo(line)


def _clash_notes(rows: list[dict[str, Any]]) -> list[str]:
    """A line for each name both the local store and the service hold: library commands
    (eval, adapt) use the local profile, jobs on the service the service's."""
    local = {r["name"]: r for r in rows if r.get("where") == "local"}
    return [
        f"{r['name']}: the local store's profile (radius {local[r['name']]['radius_m']:.2f} m) and the service's "
        f"(radius {r['radius_m']:.2f} m) share the name; library commands use the local one, jobs on the "
        "service the service's"
        for r in rows if r.get("where") == "service" and r["name"] in local
    ]


def _service_rows(server: str | None) -> list[dict[str, Any]]:
    """The user robots the service holds (GET /api/robots), as rows with `where` "service"
    and the tracking error the service measured (None while it measures); also one whose
    name the local store holds too (they are two robots). None answering at the default
    address: no rows; an explicit --server that does not answer is an error."""
    try:
        resp = httpx.get(f"{_base(server)}/api/robots", headers=_headers(), timeout=5.0)
    except httpx.HTTPError as exc:
        if server is None:
            return []
        raise ServiceError(f"cannot reach the service at {_base(server)} ({exc})") from exc
    if resp.status_code >= 400:
        raise ServiceError(f"the service's robots: {resp.status_code}: {_detail(resp)}")
    rows = []
    for r in resp.json()["items"]:
        if r["builtin"]:
            continue
        paper, err = r["paper_tracking_error_m"], r["tracking_error_m"]
        rows.append({"name": r["name"], "engine": "fast", "where": "service",
                     "limits": r["limits"], "radius_m": r["radius"], "tracking_error_m": err,
                     "paper_tracking_error_m": paper,
                     "relative_to_paper": None if paper is None or err is None else err / paper - 1.0})
    return rows


def _post_robot(document: dict[str, Any], server: str | None) -> dict[str, Any] | None:
    """POST the profile to the service; None when nothing listens at the default address
    (an explicit --server that does not answer is an error)."""
    url = f"{_base(server)}/api/robots"
    # json.dumps writes an infinite acceleration limit (no limit) as Infinity, which the
    # API's parser reads back; httpx's json= would refuse it
    body = json.dumps(document)
    headers = {**_headers(), "Content-Type": "application/json"}
    try:
        resp = httpx.post(url, content=body, headers=headers, timeout=30.0)
    except (httpx.ConnectError, httpx.ConnectTimeout) as exc:
        if server is None:
            return None
        raise ServiceError(f"cannot reach the service at {_base(server)} ({exc})") from exc
    except httpx.HTTPError as exc:
        raise ServiceError(f"the service at {_base(server)} failed: {exc}") from exc
    if resp.status_code >= 400:
        raise ServiceError(f"the service refused the robot: {resp.status_code}: {_detail(resp)}")
    return {**resp.json(), "_replaced": resp.status_code == 200}  # 200: it replaced one (201: added)


def add_robot(
    file: Annotated[Path, typer.Argument(help="YAML/JSON profile file (cenav/embodiments/profiles.py).",
                                         show_default=False)],
    server: ServerOpt = None,
    local: Annotated[bool, typer.Option("--local", help="Store it locally even if a service runs.")] = False,
    json_out: JsonFlag = False,
) -> None:
    """Add a robot: validate FILE, then register it with the service (POST /api/robots) or,
    with --local or when no service answers at the default address, in the local store
    ($CENAV_ROBOTS_DIR, default ~/.cenav/robots) where --robot NAME then finds it."""
    from cenav.embodiments.profiles import builtin_profiles, load_profile
    from cenav.embodiments.user_profiles import save_user_profile

    profile = load_profile(file)  # ConfigError names the file and the field
    if profile.name in builtin_profiles():
        raise ConfigError(f"robot '{profile.name}' is built in; choose another name")
    text = file.read_text()  # the document as written (defaults left out), already valid
    document = json.loads(text) if file.suffix.lower() == ".json" else yaml.safe_load(text)
    public = None if local else _post_robot(document, server)
    if public is not None:
        replaced = public.pop("_replaced", False)
        out = {"name": profile.name, "where": "service", "server": _base(server), "robot": public,
               "replaced": replaced}
        line = f"{'replaced' if replaced else 'added'} robot '{profile.name}' on the service at {_base(server)}"
    else:
        path = save_user_profile(profile)
        out = {"name": profile.name, "where": "local", "path": str(path),
               "limits": profile.limits.to_document()}
        why = "" if local else f" (no service at {_base(server)})"
        line = f"added robot '{profile.name}' to the local store: {path}{why}"
    from cenav.eval.suite import radius_warning

    out["warning"] = radius_warning("paper", profile.radius)  # the suite its jobs are evaluated on
    if json_out:
        emit_json(out)
        return
    typer.echo(line)
    if out["warning"]:
        typer.echo(f"warning: {out['warning']}", err=True)


def tracking_error_cmd(
    robot: Annotated[
        str, typer.Option("--robot", help="Built-in robot name or profile file.")
    ] = "go2",
    profile: Annotated[
        Path | None, typer.Option("--profile", help="YAML/JSON profile file (overrides --robot).")
    ] = None,
    trials: Annotated[int, typer.Option(help="Trials of the protocol.")] = 256,
    seed: Annotated[int, typer.Option(help="Seed of commands and plant noise.")] = 0,
    json_out: JsonFlag = False,
) -> None:
    """Measure one robot's tracking error (protocol in cenav/embodiments/tracking.py)."""
    from cenav.embodiments.profiles import get_profile, load_profile
    from cenav.embodiments.tracking import tracking_error

    check_seed(seed)
    prof = load_profile(profile) if profile is not None else get_profile(robot)
    row = _row(prof, tracking_error(prof, num_trials=trials, seed=seed))
    if json_out:
        emit_json(row)
        return
    table_console().print(_table([row], f"Tracking error of '{prof.name}'"))
    for line in _rest_notes([row]):
        typer.echo(line)


def register(app: typer.Typer) -> None:
    """Add this module's commands to `app`."""
    group = typer.Typer(invoke_without_command=True, no_args_is_help=False,
                        help="List the robots; `robots add FILE` adds one.")
    group.callback()(robots)
    group.command("add")(add_robot)
    app.add_typer(group, name="robots")
    app.command("tracking-error")(tracking_error_cmd)
