"""Where and with what a job ran: the provenance a worker records in its job's result.

`job_provenance(...)` is called in the worker process once the entry point returned; it
returns plain JSON (`{"git_commit", "machine", "expert", "suite"}`) that the results export
(`cenav.results.export`) copies into the record. Importing this module loads no torch; the
functions import it (and the expert and suite registries) when called.
"""

from __future__ import annotations

import hashlib
import os
import subprocess
from pathlib import Path
from typing import Any

from cenav.models.baselines import BASELINE_NAMES
from cenav.models.baselines import baseline_checkpoint as _baseline_checkpoint

__all__ = ["baseline_checkpoint", "cpu_model", "describe_expert", "file_sha256", "git_commit", "job_provenance",
           "machine_info", "suite_info"]

_NO_EXPERT = frozenset({"dwa"})  # evaluated policies that are no trained model


def file_sha256(path: Path) -> str:
    """sha256 hex of a file's bytes."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def git_commit(where: Path | None = None) -> str:
    """HEAD of the git checkout holding this package (or `where`), with "+dirty" when
    tracked files differ from it (the code that ran is not exactly that commit); "unknown"
    outside a checkout."""
    here = where or Path(__file__).resolve().parent
    try:
        out = subprocess.run(["git", "rev-parse", "HEAD"], cwd=here, capture_output=True, text=True,
                             timeout=5, check=True)
        status = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=here,
                                capture_output=True, text=True, timeout=10, check=True)
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    head = out.stdout.strip()
    if not head:
        return "unknown"
    return head + ("+dirty" if status.stdout.strip() else "")


def cpu_model() -> str | None:
    """The CPU's model name ("AMD EPYC"): /proc/cpuinfo's first "model name", else
    `platform.processor()`; None when neither names one."""
    import platform

    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip() or None
    except OSError:
        pass
    return platform.processor() or None


def machine_info(device: str) -> dict[str, Any]:
    """{"cores": os.cpu_count(), "torch": version, "device": `device`, "threads": torch's
    intra-op threads in this process, "cpu": `cpu_model()`, "native_bf16": whether the CPU
    runs bf16 natively (`cenav.models.precision.native_bf16`: whether training used it)}."""
    import torch

    from cenav.models.precision import native_bf16

    return {"cores": os.cpu_count() or 1, "torch": str(torch.__version__), "device": device,
            "threads": int(torch.get_num_threads()), "cpu": cpu_model(), "native_bf16": native_bf16()}


def describe_expert(expert: str | None) -> dict[str, Any] | None:
    """{"name", "sha256", "path"} of a stage-1 expert given as a shipped name ("ge-velflow")
    or a checkpoint file (a folder: its expert.pt); a file whose sha256 is a shipped
    expert's takes that name. None for no expert or a file that does not exist."""
    if not expert:
        return None
    from cenav.models.shipped import find_shipped, shipped_experts

    entry = find_shipped(expert)
    path = entry.path if entry is not None else Path(expert)
    if path.is_dir():
        path = path / "expert.pt"
    if not path.is_file():
        return None
    digest = file_sha256(path)
    if entry is None:
        entry = next((e for e in shipped_experts() if e.sha256 == digest), None)
    name = entry.name if entry is not None else f"{path.parent.name}/{path.name}"
    return {"name": name, "sha256": digest, "path": str(path.resolve())}


def suite_info(suite: str) -> dict[str, Any] | None:
    """{"name", "version", "checksum"} of a built-in suite by its registry name ("paper",
    "paper-v1"); None for another name."""
    from cenav.eval.suite import SUITES, get_suite

    if suite not in SUITES:
        return None
    s = get_suite(suite)
    return {"name": s.name, "version": int(s.version), "checksum": s.checksum}


def baseline_checkpoint(baseline: str, robot: str) -> str | None:
    """The checkpoint file the named Table 2 baseline ("bc" | "dp") of `robot` loads
    (`cenav.models.baselines.baseline_checkpoint`), or None."""
    path = _baseline_checkpoint(baseline, robot)
    return None if path is None else str(path)


def job_provenance(kind: str, device: str, expert: str | None = None, suite: str | None = None,
                   robot: str | None = None) -> dict[str, Any]:
    """The provenance of one finished job of `kind` (see the module docstring). `expert`
    "bc" | "dp" with `robot` records that robot's baseline checkpoint (name and sha256)."""
    out: dict[str, Any] = {"git_commit": git_commit(), "machine": machine_info(device)}
    if expert in BASELINE_NAMES:  # Table 2 baselines: a checkpoint per robot (cenav.models.policy)
        expert = baseline_checkpoint(expert, robot) if robot else None
    out["expert"] = describe_expert(expert if expert not in _NO_EXPERT else None)
    if kind == "evaluate" and suite:
        out["suite"] = suite_info(suite)
    return out
