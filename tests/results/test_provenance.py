"""What a worker records about where a job ran: machine, commit, expert checksum, suite version."""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

import pytest
import torch

from cenav.models.precision import native_bf16
from cenav.results.provenance import (
    cpu_model,
    describe_expert,
    git_commit,
    job_provenance,
    machine_info,
    suite_info,
)


def test_the_machine_is_this_process_as_torch_sees_it() -> None:
    m = machine_info("cpu")
    assert m == {"cores": os.cpu_count(), "torch": torch.__version__, "device": "cpu",
                 "threads": torch.get_num_threads(), "cpu": cpu_model(), "native_bf16": native_bf16()}
    if Path("/proc/cpuinfo").exists():  # Linux names its CPU
        assert m["cpu"] and m["cpu"] in Path("/proc/cpuinfo").read_text()


def test_an_expert_file_is_named_by_its_folder_and_hashed(tmp_path: Path) -> None:
    ckpt = tmp_path / "velflow" / "expert.pt"
    ckpt.parent.mkdir()
    ckpt.write_bytes(b"not really weights")
    info = describe_expert(str(ckpt.parent))  # a pretrain folder: its expert.pt
    assert info == {"name": "velflow/expert.pt", "sha256": hashlib.sha256(b"not really weights").hexdigest(),
                    "path": str(ckpt.resolve())}
    assert describe_expert(str(tmp_path / "missing.pt")) is None and describe_expert(None) is None


def test_a_job_records_commit_machine_and_for_an_evaluation_the_suite_version() -> None:
    prov = job_provenance("evaluate", "cpu", expert="dwa", suite="smoke")
    commit = prov["git_commit"]
    assert commit == git_commit() and len(commit.removesuffix("+dirty")) == 40
    assert prov["expert"] is None  # DWA is no stage-1 expert
    assert prov["suite"] == suite_info("smoke") and prov["suite"]["version"] == 1
    assert suite_info("my-world") is None
    assert "suite" not in job_provenance("adapt", "cpu")


def test_an_evaluation_of_a_table2_baseline_records_that_robots_checkpoint(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("CENAV_EXPERTS", str(tmp_path))
    assert job_provenance("evaluate", "cpu", expert="bc", suite="smoke", robot="go2")["expert"] is None
    ckpt = tmp_path / "bc-go2" / "expert.pt"  # what `cenav-cli pretrain --baseline bc --robot go2` writes
    ckpt.parent.mkdir()
    ckpt.write_bytes(b"bc weights")
    prov = job_provenance("evaluate", "cpu", expert="bc", suite="smoke", robot="go2")
    assert prov["expert"] == {"name": "bc-go2/expert.pt", "sha256": hashlib.sha256(b"bc weights").hexdigest(),
                              "path": str(ckpt.resolve())}
    assert job_provenance("evaluate", "cpu", expert="dp", suite="smoke", robot="go2")["expert"] is None
    assert job_provenance("evaluate", "cpu", expert="bc", suite="smoke", robot="spot")["expert"] is None


def test_a_checkout_with_changed_tracked_files_is_marked_dirty(tmp_path: Path) -> None:
    import subprocess

    def git(*args: str) -> None:
        subprocess.run(["git", *args], cwd=tmp_path, check=True, capture_output=True)

    git("init", "-q")
    (tmp_path / "a.txt").write_text("1")
    git("add", "a.txt")
    git("-c", "user.name=t", "-c", "user.email=t@t", "commit", "-q", "-m", "x")
    clean = git_commit(tmp_path)
    assert len(clean) == 40
    (tmp_path / "a.txt").write_text("2")
    assert git_commit(tmp_path) == clean + "+dirty"
