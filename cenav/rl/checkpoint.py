"""Refiner training checkpoints: everything needed to resume a stage-2 run or deploy it.

A checkpoint is one torch file (written atomically) holding a dict:
    format ("cenav-refiner"), version, robot, variant, limits (vx, vy, vyaw; each a
    number s for the range (-s, s) or a pair (lo, hi), `VelocityLimits.axes()`),
    refiner_params, model (state_dict), optimizer (state_dict), iteration (next iteration
    to run), planned_iterations (or None while a minutes budget is still being estimated),
    schedule (LambdaSchedule fields or None), elapsed_s (training wall-clock so far),
    rng (torch CPU RNG + env / PPO generator states), world_seed, history (validation
    points), expert_file (file name next to the checkpoint, or None), config (AdaptConfig
    as a dict). Only tensors and plain containers are stored, so loading uses
    `weights_only=True` and never runs pickled code from a user-supplied file.
"""

from __future__ import annotations

import os
import pickle
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import torch

from cenav.errors import ConfigError

__all__ = [
    "CHECKPOINT_FORMAT",
    "CHECKPOINT_VERSION",
    "ResumePoint",
    "is_refiner_checkpoint",
    "load_checkpoint",
    "resolve_checkpoint",
    "resume_point",
    "save_checkpoint",
]

CHECKPOINT_FORMAT = "cenav-refiner"
CHECKPOINT_VERSION = 1


def save_checkpoint(path: Path | str, payload: dict[str, Any]) -> Path:
    """Write `payload` (plus format/version tags) atomically to `path` (tmp + rename)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    torch.save({"format": CHECKPOINT_FORMAT, "version": CHECKPOINT_VERSION, **payload}, tmp)
    os.replace(tmp, path)
    return path


def resolve_checkpoint(path: Path | str) -> Path:
    """The checkpoint file meant by `path`: itself, or `path/checkpoints/last.pt` for an
    adapt run folder (what `cenav-cli adapt --out` wrote)."""
    path = Path(path)
    return path / "checkpoints" / "last.pt" if path.is_dir() else path


def load_checkpoint(path: Path | str) -> dict[str, Any]:
    """The payload of a refiner checkpoint; ConfigError if missing, corrupt or foreign."""
    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"refiner checkpoint {path} does not exist")
    try:
        payload = torch.load(path, map_location="cpu", weights_only=True)  # no pickled code
    except (RuntimeError, EOFError, OSError, pickle.UnpicklingError, zipfile.BadZipFile) as exc:
        raise ConfigError(f"refiner checkpoint {path} is corrupt or unreadable: {exc}") from exc
    if not isinstance(payload, dict) or payload.get("format") != CHECKPOINT_FORMAT:
        raise ConfigError(f"{path} is not a CE-Nav refiner checkpoint")
    if payload.get("version") != CHECKPOINT_VERSION:
        raise ConfigError(f"{path}: unsupported refiner checkpoint version {payload.get('version')}")
    return payload


def is_refiner_checkpoint(path: Path | str) -> bool:
    """Whether `path` is a readable refiner checkpoint (used by the policy registry)."""
    try:
        load_checkpoint(path)
    except ConfigError:
        return False
    return True


@dataclass(frozen=True)
class ResumePoint:
    """Where a run resumed from its checkpoint continues.

    Attributes:
        iteration: the next PPO iteration to run (= iterations completed).
        elapsed_s: training wall-clock already spent [s] (counts against a minutes budget).
        planned_iterations: the frozen planned N of the λ schedule (None: not fixed yet).
        validation_points: validation points recorded so far (the curve continues after them).
    """

    iteration: int
    elapsed_s: float
    planned_iterations: int | None
    validation_points: int


def resume_point(path: Path | str) -> ResumePoint:
    """What resuming from refiner checkpoint `path` continues from; ConfigError if unreadable."""
    p = load_checkpoint(path)
    planned = p.get("planned_iterations")
    return ResumePoint(iteration=int(p["iteration"]), elapsed_s=float(p["elapsed_s"]),
                       planned_iterations=None if planned is None else int(planned),
                       validation_points=len(p.get("history") or []))
