"""`cenav-cli results`: the paper's tables and claims, from the service or from results files.

- `results --table main` (service mode): the newest experiment of the table, filled live
  from the service (`GET /api/results`), paper values in brackets; `--json` (or
  `--format json`) prints the response.
- `results export JOB_ID --out results/...`: the results record of a finished evaluate (or
  adapt) job, read over REST (`GET /api/results/records/{id}`), written as one JSON file.
- `results --from results/ --table ablation|main|cross --format md|json`: a table built from
  the files alone (no service): mean ± std over seeds, n, paper values beside.
- `results --from results/ --claims`: one line per claim of the paper with a verdict.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any

import typer

from cenav import vocabulary as vocab
from cenav.cli.output import emit_json, table_console
from cenav.cli.service import JsonOpt, ServerOpt, _base, _request
from cenav.errors import ConfigError

__all__ = ["cell_text", "register", "results_grid"]

_FORMATS = ("md", "json")

results_app = typer.Typer(help="The paper's tables and claims: from the service, or --from results files; "
                               "`results export JOB_ID` writes a results file.")


@results_app.callback(invoke_without_command=True)
def results(
    ctx: typer.Context,
    table: Annotated[str | None, typer.Option("--table", help=vocab.choices(vocab.TABLES))] = None,
    from_: Annotated[Path | None, typer.Option("--from", help="a folder of results files (no service needed)")] = None,
    format_: Annotated[str | None, typer.Option("--format", help="with --from: md (default) | json; without "
                                                                  "--from only json (as --json)")] = None,
    claims: Annotated[bool, typer.Option("--claims", help="with --from: check the paper's claims")] = False,
    ett_from: Annotated[Path | None, typer.Option(
        "--ett-from", help="with --claims: a folder of pure-rl runs with a longer budget for the ETT ratio "
                           "(e.g. results/ett/); default: FROM/ett, marked separate by a SEPARATE.md")] = None,
    server: ServerOpt = None, json_: JsonOpt = False,
) -> None:
    """A paper table filled with measured numbers (paper values in brackets)."""
    if ctx.invoked_subcommand is not None:
        return
    if table is not None and table not in vocab.TABLES:
        raise ConfigError(f"--table must be one of {vocab.choices(vocab.TABLES)}, got {table!r}")
    if format_ is not None and format_ not in _FORMATS:
        raise ConfigError(f"--format must be md | json, got {format_!r}")
    if ett_from is not None and not claims:
        raise ConfigError("--ett-from is read by --claims: give --claims too")
    if from_ is None:
        given = [opt for opt, on in (("--claims", claims), ("--format md", format_ == "md")) if on]
        if given:
            reads = "read" if len(given) > 1 else "reads"
            raise ConfigError(f"{' and '.join(given)} {reads} results files: give --from results/")
        _service_table(table or "main", server, json_ or format_ == "json")
        return
    _from_files(from_, table, "json" if json_ else (format_ or "md"), claims, ett_from)


def _service_table(table: str, server: str | None, as_json: bool) -> None:
    out = _request("GET", server, "/api/results", params={"table": table})
    if as_json:
        emit_json(out)
        return
    table_console().print(results_grid(out))


def _from_files(folder: Path, table: str | None, fmt: str, claims: bool, ett_from: Path | None = None) -> None:
    from cenav.results.claims import check_claims, claim_line
    from cenav.results.record import load_records
    from cenav.results.tables import build_table, table_json, table_markdown

    if table is None and not claims:
        raise ConfigError("give --table ablation|main|cross or --claims with --from")
    records = load_records(folder)
    payload: dict[str, Any] = {}
    if table is not None:
        built = build_table(table, records)
        if fmt == "md":
            typer.echo(table_markdown(built), nl=False)
        payload["table"] = table_json(built)
        if not any(row.files for row in built.rows):
            typer.echo(_nothing_used(folder, table, records), err=True)
    if claims:
        checked = check_claims(records, _long_runs(folder, ett_from, records))
        if fmt == "md":
            if table is not None:
                typer.echo("")
            for c in checked:
                typer.echo(claim_line(c))
        payload["claims"] = [{"claim": c.claim, "measured": c.measured, "paper": c.paper, "verdict": c.verdict}
                             for c in checked]
    if fmt == "json":
        emit_json(payload if table is not None and claims else payload.get("table", payload.get("claims")))


def _long_runs(folder: Path, ett_from: Path | None, records: list[Any]) -> list[Any] | None:
    """The ETT ratio's longer pure-rl runs: `--ett-from`'s records (refused when it holds
    none), else those of FROM/ett when that folder is marked separate (`SEPARATE.md`: so that
    `--from` does not also read them as Table 1 cells), else None (Table 1's own runs). A
    record that FROM's records hold too is refused: it would count twice."""
    from cenav.results.record import SEPARATE, SUPERSEDED, load_records

    if ett_from is None:
        default = folder / "ett"
        if not default.is_dir() or (default / SUPERSEDED).exists():
            return None
        if not (default / SEPARATE).exists():
            raise ConfigError(f"{default} holds the ETT ratio's longer runs but no {SEPARATE}: add one (saying what "
                              f"they are), or --from reads them as cells of Table 1 too")
        runs = load_records(default)
    else:
        if not ett_from.is_dir():
            raise ConfigError(f"--ett-from {ett_from}: no such folder")
        runs = load_records(ett_from)
        if not runs:
            raise ConfigError(f"--ett-from {ett_from}: the folder holds no results file")
    twice = sorted({r.job_id for _, r in runs} & {r.job_id for _, r in records})
    if twice:
        raise ConfigError(f"--ett-from {ett_from or folder / 'ett'}: job(s) {', '.join(twice[:3])} are in --from "
                          f"{folder} too; give a folder of the longer runs only")
    return runs or None


def _nothing_used(folder: Path, table: str, records: list[Any]) -> str:
    """The note for a table none of whose cells a file in `folder` fills: how many files were
    read, and what they hold, so an empty table does not read as "nothing measured"."""
    if not records:
        return f"note: {folder} holds no results file; every cell is 'not measured'"
    held = sorted({f"{r.method} on {r.config.robot}, suite {r.suite.name}" for _, r in records})
    shown = "; ".join(held[:5]) + (f"; and {len(held) - 5} more" if len(held) > 5 else "")
    return (f"note: {len(records)} results file(s) read from {folder}, none of them a cell of table {table} "
            f"(its rows are paper-suite runs of the paper's methods and robots); they hold: {shown}")


@results_app.command("export")
def export(
    job_id: Annotated[str, typer.Argument(help="a succeeded evaluate job, or an adapt job with a succeeded evaluation")],
    out: Annotated[str, typer.Option("--out", help="the .json file to write, or a folder (then "
                                                   "<method>-<robot>-seed<seed>-<job>.json in it)")],
    method: Annotated[str | None, typer.Option(help="the table row's method when the job does not tell it "
                                                    "(e.g. bc, dp); another than the job's is refused")] = None,
    server: ServerOpt = None, json_: JsonOpt = False,
) -> None:
    """Write the results record of a finished job (read from the service) to a file."""
    from cenav.results.export import record_filename
    from cenav.results.record import METHODS, ResultRecord

    if method is not None and method not in METHODS:
        raise ConfigError(f"--method must be one of {vocab.choices(METHODS)}, got {method!r}")
    as_file = _export_target(out)
    params = {"method": method} if method else {}
    data = _request("GET", server, f"/api/results/records/{job_id}", params=params)
    record = ResultRecord.from_json(data, f"{_base(server)} job {job_id}")
    path = Path(out) if as_file else Path(out) / record_filename(record)
    try:
        record.save(path)
    except OSError as exc:
        blocking = next((p for p in path.parents if p.exists() and not p.is_dir()), None)
        why = f"{blocking} is a file, not a folder" if blocking is not None else (exc.strerror or str(exc))
        raise ConfigError(f"cannot write {path}: {why}") from None
    if json_:
        emit_json({"path": str(path), "record": record.to_json()})
    else:
        typer.echo(f"{path}: {record.method} on {record.config.robot}, mSR {record.msr:.3f}, "
                   f"mSPL {record.mspl:.3f}" + ("" if record.ett_h is None else f", ETT {record.ett_h:.2f} h"))


def _export_target(out: str) -> bool:
    """Whether `--out` names the file to write (True) or a folder to write into (False): a
    name ending in .json that is not a folder is the file; an existing folder, or a new name
    without a suffix, is a folder. An empty name, or a new one with another suffix (a typo
    that would become a folder named like a file), is a ConfigError."""
    if not out.strip():
        raise ConfigError("--out is empty: give the .json file to write or a folder")
    path = Path(out)
    if path.is_dir():
        return False
    if path.suffix == ".json":
        return True
    if path.suffix:
        raise ConfigError(f"--out {out}: a results file ends in .json; give a .json file or a folder")
    return False


# what a cell without a measured value shows, by the state of the job behind it
_NO_VALUE = {"failed": "failed", "cancelled": "cancelled", "queued": "pending", "running": "running",
             "succeeded": "n/a", None: "–"}


def cell_text(cell: dict[str, Any]) -> str:
    """One results cell as text: the measured value, the mean over its seeds, with "± std"
    (from two seeds on) and "(n=k)" where the cell counts seeds (or what its jobs are doing)
    and the paper's value in brackets, e.g. "0.8100 [0.8575]", "0.8100 ± 0.0200 (n=3)
    [0.8575]", "failed [0.64]", "pending", "–" (no job)."""
    if cell.get("value") is not None:
        value = f"{cell['value']:.4f}"
        value += "" if cell.get("std") is None else f" ± {cell['std']:.4f}"
        value += "" if cell.get("n") is None else f" (n={cell['n']})"
    else:
        value = _NO_VALUE.get(cell.get("state"), str(cell.get("state")))
    paper = "" if cell.get("paper") is None else f" [{cell['paper']:.4g}]"
    return value + paper


def results_grid(out: dict[str, Any]) -> Any:
    """The rich Table of a `GET /api/results` body; text is escaped (rich would read
    "[paper]" as markup and drop it)."""
    from rich.markup import escape
    from rich.table import Table

    grid = Table(title=escape(f"{out['table']} (measured [paper])"))
    grid.add_column("method")
    for col in out["columns"]:
        grid.add_column(escape(col), justify="right")
    for row in out["rows"]:
        cells = [escape(cell_text(row["cells"].get(col) or {})) for col in out["columns"]]
        grid.add_row(escape(row["method"]), *cells)
    return grid


def register(app: typer.Typer) -> None:
    """Add `results` (and `results export`) to `app`."""
    app.add_typer(results_app, name="results")
