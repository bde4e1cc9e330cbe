"""Bad option values of the local commands are refused at the edge, before any work starts:
one `error:` line on stderr naming the flag, exit status 2 (the console entry's handler of
`CENavError`, cenav/cli/main.py); and the help text says what the commands do."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

import pytest
import typer
from rich.text import Text
from typer.testing import CliRunner

from cenav.cli.main import _app

# every local command taking --seed, with the options it needs to get as far as its checks
SEED_COMMANDS: dict[str, list[str]] = {
    "eval": ["eval", "--policy", "dwa", "--robot", "go2", "--suite", "smoke"],
    "adapt": ["adapt", "--robot", "go2", "--iterations", "1", "--envs", "4", "--expert", "ge-velflow"],
    "pretrain": ["pretrain", "--out", "{tmp}/pretrain"],
    "tracking-error": ["tracking-error", "--robot", "go2", "--trials", "8"],
    "robots": ["robots", "--trials", "8"],
    "bench sim": ["bench", "sim", "--envs", "4", "--steps", "1", "--warmup", "0"],
    "sysid": ["sysid", "--name", "probe", "--mujoco", "go2", "--duration", "1", "--out", "{tmp}/probe.yaml"],
    "expert modes": ["expert", "modes", "--expert", "ge-velflow", "--n", "8"],
    "expert diagnose": ["expert", "diagnose", "--expert", "ge-velflow", "--dataset", "{tmp}/dataset"],
}
DEVICE_COMMANDS = ("eval", "adapt", "pretrain")


def _run(argv: list[str], capsys: pytest.CaptureFixture[str], tmp_path: Path) -> tuple[int, str]:
    """(exit status, stderr) of the console script `cenav-cli ARGV` (cenav.cli.main.app)."""
    from cenav.cli.main import app

    old = sys.argv
    sys.argv = ["cenav-cli", *(a.format(tmp=tmp_path) for a in argv)]
    try:
        with pytest.raises(SystemExit) as exc:
            app()
    finally:
        sys.argv = old
    return int(exc.value.code or 0), capsys.readouterr().err


def _one_error_line(err: str) -> str:
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), err
    return lines[0]


def _commands(command: Any, path: tuple[str, ...] = ()) -> dict[str, Any]:
    """Every command of the click tree under `command`, by its space-separated path."""
    found = {" ".join(path): command}
    for name, sub in getattr(command, "commands", {}).items():
        found |= _commands(sub, (*path, name))
    return found


def test_every_local_command_with_a_seed_or_device_is_checked_here() -> None:
    commands = _commands(typer.main.get_command(_app))
    local = {p: c for p, c in commands.items() if p and not p.startswith("submit")}  # submit: the service checks
    with_seed = {p for p, c in local.items() if any(o.name == "seed" for o in c.params)}
    with_device = {p for p, c in local.items() if any(o.name == "device" for o in c.params)}
    assert with_seed == set(SEED_COMMANDS)
    assert with_device == set(DEVICE_COMMANDS)


@pytest.mark.parametrize("command", sorted(SEED_COMMANDS))
@pytest.mark.parametrize("seed", ["-1", str(2**31)])
def test_a_seed_outside_the_services_range_is_one_error_line_naming_the_flag(
        command: str, seed: str, capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    code, err = _run([*SEED_COMMANDS[command], "--seed", seed], capsys, tmp_path)
    assert code == 2
    assert _one_error_line(err) == f"error: --seed must be in [0, 2147483647], got {seed}"
    assert not (tmp_path / "pretrain").exists() and not (tmp_path / "probe.yaml").exists()


@pytest.mark.parametrize("command", DEVICE_COMMANDS)
def test_an_unknown_device_is_one_error_line_naming_the_flag_and_the_devices_there(
        command: str, capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    code, err = _run([*SEED_COMMANDS[command], "--device", "bogus"], capsys, tmp_path)
    assert code == 2
    line = _one_error_line(err)
    assert line.startswith("error: --device 'bogus' is not a torch device; available: cpu")


@pytest.mark.parametrize("command", DEVICE_COMMANDS)
def test_cuda_without_a_gpu_is_one_error_line_saying_so(
        command: str, capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    import torch

    if torch.cuda.is_available():
        pytest.skip("this torch sees a GPU")
    code, err = _run([*SEED_COMMANDS[command], "--device", "cuda"], capsys, tmp_path)
    assert code == 2
    assert _one_error_line(err) == ("error: --device 'cuda' is not available on this machine "
                                    "(torch.cuda.is_available() is false); available: cpu")


@pytest.fixture
def no_training(monkeypatch: pytest.MonkeyPatch) -> None:
    """`adapt` fails the test if it draws its progress bar or builds a training run."""
    def started(*_args: object, **_kwargs: object) -> None:
        raise AssertionError("training started before the input was checked")

    monkeypatch.setattr("cenav.cli.progress.ProgressReporter", started)
    monkeypatch.setattr("cenav.rl.adapt.TrainingRun", started)


@pytest.mark.parametrize(("extra", "message"), [
    (["--robot", "bogus"], "error: unknown robot 'bogus'; known: go2, spot, magicdog, h1, hummingbird"),
    (["--expert", "/nope.pt"], "error: expert checkpoint /nope.pt does not exist (a checkpoint file, a pretrain folder, or a shipped expert: "),
    (["--expert", "ge-regression"], "error: variant 'cenav' needs a velflow expert; shipped expert "
                                    "'ge-regression' is a regression expert"),
    (["--expert", "ge-velflow", "--final-suite", "bogus"], "error: final_suite: unknown suite 'bogus' (built-in: "),
    (["--expert", "ge-velflow", "--validation-suite", "bogus"],
     "error: validation_suite: unknown suite 'bogus' (built-in: "),
])
def test_adapt_refuses_bad_input_before_training_starts(
        extra: list[str], message: str, no_training: None, capsys: pytest.CaptureFixture[str],
        tmp_path: Path) -> None:
    code, err = _run(["adapt", "--iterations", "1", "--envs", "4", "--out", "{tmp}/run", *extra], capsys, tmp_path)
    assert code == 2
    assert _one_error_line(err).startswith(message)
    assert not (tmp_path / "run").exists()


def _help_texts(command: Any, path: str) -> list[tuple[str, str]]:
    texts = [(path, command.help or "")]
    texts += [(f"{path} --{p.name}", getattr(p, "help", None) or "") for p in command.params]
    return texts


def test_every_help_text_is_shown_as_written() -> None:
    """Rich markup would eat a unit such as "[min]" or "[m]" (help showing "training budget
    of ..."): a bracket in a help text is escaped ("\\[min]")."""
    for path, command in _commands(typer.main.get_command(_app)).items():
        for where, text in _help_texts(command, path or "cenav-cli"):
            assert Text.from_markup(text).plain == text.replace("\\[", "["), where


def test_wait_documents_the_exit_status_of_a_timeout(
        idle_api: Any, capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    import httpx

    commands = _commands(typer.main.get_command(_app))
    assert "2 (one `error:` line) if it is still not done after --timeout" in " ".join(commands["wait"].help.split())
    timeout_help = next(p.help for p in commands["wait"].params if p.name == "timeout")
    assert "exit 2" in timeout_help
    with idle_api(tmp_path / "data") as api:  # no dispatcher: the job stays queued
        spec = {"robot": "go2", "policy": "dwa", "suite": "smoke"}
        job = httpx.post(f"{api.url}/api/jobs", json={"kind": "evaluate", "spec": spec}, timeout=30).json()["id"]
        code, err = _run(["wait", job, "--timeout", "0", "--server", api.url], capsys, tmp_path)
    assert code == 2
    assert _one_error_line(err) == f"error: job {job} still queued after 0 s"


@pytest.mark.parametrize(("argv", "named"), [
    (["--claims"], "--claims reads"),
    (["--format", "md"], "--format md reads"),
    (["--claims", "--format", "md"], "--claims and --format md read"),
])
def test_results_without_from_names_the_options_given(
        argv: list[str], named: str, capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    code, err = _run(["results", *argv], capsys, tmp_path)
    assert code == 2
    assert _one_error_line(err) == f"error: {named} results files: give --from results/"


def test_results_format_json_without_from_prints_the_services_table_as_its_help_says(
        idle_api: Any, tmp_path: Path) -> None:
    with idle_api(tmp_path / "data") as api:
        out = CliRunner().invoke(_app, ["results", "--format", "json", "--server", api.url])
    assert out.exit_code == 0, out.output
    assert out.output.strip().startswith("{") and '"table": "main"' in out.output
    results = _commands(typer.main.get_command(_app))["results"]
    assert "without --from only json" in next(p.help for p in results.params if p.name == "format_")


def test_a_negative_wait_timeout_is_one_error_line(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    code, err = _run(["wait", "j-1", "--timeout", "-5", "--server", "http://127.0.0.1:9"], capsys, tmp_path)
    assert code == 2 and _one_error_line(err) == "error: --timeout must be >= 0 seconds, got -5.0"


def test_a_local_adapt_without_expert_uses_the_shipped_one_and_takes_num_envs_as_the_service_does(
        tmp_path: Path) -> None:
    """`cenav-cli adapt` refused a guided variant without --expert, and took only --envs,
    where `submit adapt` defaults to the shipped ge-velflow and takes --num-envs."""
    import torch

    out = CliRunner().invoke(_app, ["adapt", "--robot", "go2", "--iterations", "1", "--num-envs", "8", "--steps", "4",
                                    "--validation-suite", "", "--out", str(tmp_path / "run"), "--json"])
    assert out.exit_code == 0, out.output
    ckpt = torch.load(tmp_path / "run" / "checkpoints" / "last.pt", weights_only=False)
    assert ckpt["config"]["expert"] == "ge-velflow" and ckpt["expert_kind"] == "velflow"
    assert ckpt["config"]["num_envs"] == 8


def test_a_profile_file_robot_is_titled_by_the_name_inside_it(tmp_path: Path) -> None:
    profile = tmp_path / "my-robot-v3.yaml"
    profile.write_text("name: widebot\nradius: 0.3\nlimits: {vx: 1.0, vy: 0.5, vyaw: 1.0}\n")
    out = CliRunner().invoke(_app, ["eval", "--policy", "dwa", "--robot", str(profile), "--suite", "smoke"],
                             env={"COLUMNS": "200"})
    assert out.exit_code == 0, out.output
    assert "dwa on widebot — suite smoke" in out.output and "my-robot-v3" not in out.output, out.output


@pytest.fixture
def bad_files(tmp_path: Path) -> Path:
    """Files a user may hand over by mistake: JSON that is no suite, broken JSON, a binary
    file, an empty folder, and a file where a folder is expected."""
    (tmp_path / "pairs.json").write_text('{"pairs": []}')
    (tmp_path / "broken.json").write_text('{"boxes": [1, 2')
    (tmp_path / "photo.png").write_bytes(b"\x89PNG\r\n\x1a\n\xff\xfe")
    (tmp_path / "empty").mkdir()
    (tmp_path / "a-file").write_text("x\n")
    (tmp_path / "log.csv").write_text("timestamp,cmd_vx,cmd_vy,cmd_vyaw,x,y,yaw\n")
    return tmp_path


ADAPT = ["adapt", "--robot", "go2", "--iterations", "1", "--envs", "4", "--out", "{tmp}/run"]


@pytest.mark.parametrize(("argv", "message"), [
    ([*ADAPT, "--expert", "ge-velflow", "--final-suite", "{tmp}/pairs.json"],
     "error: final_suite: suite file {tmp}/pairs.json: invalid suite file: no field 'boxes'"),
    ([*ADAPT, "--expert", "ge-velflow", "--validation-suite", "{tmp}/broken.json"],
     "error: validation_suite: suite file {tmp}/broken.json: not readable JSON"),
    ([*ADAPT, "--expert", "{tmp}/empty"], "error: expert checkpoint {tmp}/empty holds no expert.pt"),
    (["sysid", "--name", "Go2-ID", "--mujoco", "go2", "--duration", "1"],
     "error: --name 'Go2-ID': a robot name is 1-64 characters of a-z, 0-9, '_' or '-'"),
    (["sysid", "--name", "probe", "--csv", "{tmp}/log.csv", "--like", "go2", "--log-out", "{tmp}/l.csv"],
     "error: --log-out goes with --mujoco"),
    (["sysid", "--name", "probe", "--mujoco", "go2", "--duration", "1", "--out", "{tmp}/a-file/p.yaml"],
     "error: --out {tmp}/a-file/p.yaml: cannot make its folder"),
    (["pretrain", "--baseline", "bc", "--preset", "tiny", "--out", "{tmp}/run"],
     "error: baseline 'bc' needs a robot (--robot go2, ...)"),
    (["pretrain", "--preset", "tiny", "--threads", "-1", "--out", "{tmp}/run"], "error: threads must be >= 1"),
    (["dwa", "tune", "--robot", "ideal", "--pairs", "1"], "error: --robot ideal: DWA is tuned to a robot's"),
    (["bench", "policy", "--threads", "0"], "error: --threads and --repeats must be >= 1, got 0 and 200"),
    (["bench", "train", "--iterations", "0", "--envs", "4"],
     "error: --iterations, --envs, --steps and --epochs must be >= 1, got 0, 4"),
    (["expert", "modes", "--expert", "ge-velflow", "--n", "1"], "error: --n must be >= 2 samples"),
    (["expert", "modes", "--expert", "ge-velflow", "--goal", "1"], "error: goal must lie behind the box (> 1.9 m)"),
    (["expert", "modes", "--expert", "ge-velflow", "--speed", "2"], "error: speed must lie in [0, 1.5] m/s, got 2.0"),
    (["expert", "modes", "--expert", "ge-velflow", "--box-width", "0"], "error: box width must lie in [0.05, 9] m"),
    (["robots", "add", "{tmp}/photo.png", "--local"], "error: profile file '{tmp}/photo.png' is not UTF-8 text"),
    (["eval", "--policy", "dwa", "--robot", "go2", "--suite", "{tmp}/broken.json"],
     "error: suite file {tmp}/broken.json: not readable JSON"),
    (["eval", "--policy", "dwa", "--robot", "go2", "--engine", "mujoco", "--workers", "0"],
     "error: workers must be >= 1 processes, got 0"),
])
def test_input_the_fifth_review_found_is_one_error_line_before_any_work(
        argv: list[str], message: str, bad_files: Path, no_training: None,
        capsys: pytest.CaptureFixture[str]) -> None:
    """Each was a traceback, a late error (after a recording, a training or a suite's
    generation) or a silent default before (docs/DESIGN.md §3, stop 29)."""
    code, err = _run(argv, capsys, bad_files)
    assert code == 2, err
    assert _one_error_line(err).startswith(message.format(tmp=bad_files))
    assert not (bad_files / "run").exists()


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--driver", "nope.pt"], "error: driver 'nope.pt' is neither"),
        (["--init", "ge-regression"], "error: init 'ge-regression' is a regression expert, not velflow"),
        (["--driver", "ge-velflow", "--execute", "kept"], "error: execute 'kept' names what DWA executes"),
        (["--baseline", "bc", "--robot", "go2", "--init", "ge-regression"], "error: baseline 'bc' imitates"),
    ],
)
def test_a_dagger_round_with_bad_input_is_one_error_line_before_any_work(
        extra: list[str], message: str, capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    code, err = _run(["pretrain", "--preset", "tiny", "--out", "{tmp}/round", *extra], capsys, tmp_path)
    assert code == 2
    assert _one_error_line(err).startswith(message)
    assert not (tmp_path / "round").exists()
