"""`cenav-cli expert ship`: a trained expert becomes a shipped one, with its provenance."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from typer.testing import CliRunner

from cenav.cli.main import _app
from cenav.eval.suite import get_suite
from cenav.expert.dataset import ShardedDataset
from cenav.models.shipped import load_shipped, probe_value

runner = CliRunner()


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("ship") / "run"
    args = ["pretrain", "--preset", "tiny", "--expert", "velflow", "--out", str(out), "--steps", "4",
            "--batch-size", "32", "--threads", "1", "--json"]
    result = runner.invoke(_app, args)
    assert result.exit_code == 0, result.output
    return out


def test_ship_records_dataset_suite_and_training_and_the_file_loads(tiny_run: Path, tmp_path: Path) -> None:
    result = runner.invoke(_app, ["expert", "ship", str(tiny_run), "--name", "ge-velflow", "--to", str(tmp_path), "--json"])
    assert result.exit_code == 0, result.output
    entry = json.loads(result.output)
    ds = ShardedDataset(tiny_run / "dataset")
    assert entry["dataset"]["checksum"] == ds.checksum and entry["dataset"]["pairs"] == ds.num_pairs
    assert entry["suite"] == {"name": "paper", "version": 2, "checksum": get_suite("paper").checksum}
    assert entry["train_steps"] == 4 and entry["loss_name"] == "nll" and entry["git_commit"]
    assert (entry["weighting"], entry["lr_final_fraction"]) == ("pairs", 0.1)  # the recipe, not only the data
    metrics = json.loads((tiny_run / "metrics.json").read_text())
    assert entry["heldout_loss"] == metrics["val/nll"]
    model = load_shipped("ge-velflow", directory=tmp_path)
    assert probe_value(model) == pytest.approx(entry["probe_log_density"], abs=1e-5)


def _cli(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-c", "from cenav.cli.main import app; app()", *args],
                          capture_output=True, text=True, timeout=120)


def test_ship_refuses_a_bad_name_and_an_unfinished_folder(tiny_run: Path, tmp_path: Path) -> None:
    half = tmp_path / "half"
    shutil.copytree(tiny_run, half)
    (half / "metrics.json").unlink()
    for args, message in (((str(tiny_run), "--name", "velflow"), "ge-<kind>"),
                          ((str(half), "--name", "ge-x"), "not a finished pretrain folder")):
        proc = _cli("expert", "ship", *args, "--to", str(tmp_path / "ship"))
        assert proc.returncode == 2 and proc.stderr.startswith("error:") and message in proc.stderr, proc.stderr
    assert not (tmp_path / "ship").exists()
