"""The General Experts shipped with the project (paper §3.2: trained once, reused on every
robot): fp16 weights in `cenav/models/shipped/`, one manifest, loaded by name.

A shipped expert is an ordinary expert checkpoint (`cenav.models.checkpoint`) whose floating
weights are stored as float16 (half the bytes; they are upcast to float32 on load). The
manifest `shipped/manifest.json` records, per name: kind, file, sha256 of the file, parameter
count, the dataset it was trained on (name, checksum, pairs, states), the suite version of
the benchmark at that time, held-out loss, training steps and seconds, git commit, and a
probe: the log-density of a fixed observation-action pair, re-computed by the tests.
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import torch
from torch import nn

from cenav.errors import ConfigError
from cenav.models.checkpoint import load_expert, load_expert_file, save_expert

__all__ = [
    "SHIPPED_DIR",
    "ShippedExpert",
    "expert_path",
    "file_sha256",
    "find_shipped",
    "load_expert_named",
    "load_shipped",
    "probe_batch",
    "probe_value",
    "ship_expert",
    "shipped_experts",
]

SHIPPED_DIR = Path(__file__).parent / "shipped"
MANIFEST = "manifest.json"


@dataclass(frozen=True)
class ShippedExpert:
    """One manifest entry (see module docstring); `info` holds the whole entry."""

    name: str
    kind: str
    path: Path
    sha256: str
    info: dict[str, Any]


def file_sha256(path: Path) -> str:
    """sha256 hex of a file's bytes."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def _manifest(directory: Path) -> dict[str, dict[str, Any]]:
    path = directory / MANIFEST
    if not path.is_file():
        return {}
    try:
        data = json.loads(path.read_text())
    except json.JSONDecodeError as exc:
        raise ConfigError(f"{path} is not valid JSON: {exc}") from exc
    return data.get("experts", {})


def shipped_experts(directory: Path = SHIPPED_DIR) -> list[ShippedExpert]:
    """Every expert of the manifest, in manifest order."""
    return [
        ShippedExpert(name, e["kind"], directory / e["file"], e["sha256"], e)
        for name, e in _manifest(directory).items()
    ]


def find_shipped(name: str, directory: Path = SHIPPED_DIR) -> ShippedExpert | None:
    """The manifest entry `name` ("ge-velflow", ...), or None."""
    return next((e for e in shipped_experts(directory) if e.name == name), None)


def load_shipped(
    name: str, device: torch.device | str = "cpu", directory: Path = SHIPPED_DIR, verify: bool = True
) -> nn.Module:
    """The shipped expert `name` in eval mode, float32 on `device`. With `verify`, the file's
    sha256 must match the manifest (ConfigError otherwise, or for an unknown name)."""
    entry = find_shipped(name, directory)
    if entry is None:
        known = ", ".join(e.name for e in shipped_experts(directory)) or "none"
        raise ConfigError(f"no shipped expert {name!r} (shipped: {known})")
    if not entry.path.is_file():
        raise ConfigError(f"shipped expert {name!r}: file {entry.path} is missing")
    if verify and file_sha256(entry.path) != entry.sha256:
        raise ConfigError(f"shipped expert {name!r}: {entry.path} does not match its manifest checksum")
    return load_expert(entry.path, expect_kind=entry.kind, device=device).float()


def probe_batch() -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """A fixed observation and action: scan (1, 144) of a 1 m box 1.5 m ahead in open space
    (4 m elsewhere), state (1, 7) goal 4 m ahead at 1 m/s, action (1, 3) = (1.0, 0, 0)."""
    i = torch.arange(144, dtype=torch.float32)
    angles = torch.remainder(2 * math.pi * i / 144 + math.pi, 2 * math.pi) - math.pi  # ray i at 2 pi i / R
    scan = torch.full((1, 144), 4.0)
    ahead = angles.abs() < math.atan2(0.5, 1.5)
    scan[0, ahead] = 1.5 / torch.cos(angles[ahead])
    state = torch.tensor([[1.0, 0.0, 0.0, 1.0, 0.0, 0.0, 4.0]])
    return scan, state, torch.tensor([[1.0, 0.0, 0.0]])


def probe_value(model: nn.Module) -> float:
    """The probe's log p(action | obs) (VelFlow) or the squared error of the regression
    output to the probe action (other kinds): a fingerprint of the weights."""
    scan, state, action = probe_batch()
    with torch.no_grad():
        if getattr(model, "kind", "") == "velflow":
            return float(model.log_prob(action, scan, state)[0])
        if getattr(model, "kind", "") == "regression":
            return float((model.sample(scan, state)[0, 0] - action[0]).square().sum())
        gen = torch.Generator().manual_seed(0)
        return float((model.sample(scan, state, generator=gen)[0, 0] - action[0]).square().sum())


def ship_expert(
    checkpoint: Path, name: str, info: dict[str, Any], directory: Path = SHIPPED_DIR
) -> ShippedExpert:
    """Store `checkpoint` as the shipped expert `name` (fp16 weights) and record it in the
    manifest with `info` (dataset, suite, held-out loss, training time, git commit, ...)."""
    payload = load_expert_file(checkpoint)
    model = load_expert(checkpoint, expect_kind=payload["kind"])
    half = model.half()
    directory.mkdir(parents=True, exist_ok=True)
    file = f"{name}.pt"
    save_expert(directory / file, half, extra={**payload.get("extra", {}), "dtype": "float16"})
    shipped = load_shipped_file(directory / file, payload["kind"])
    entry = {
        **info,
        "kind": payload["kind"],
        "file": file,
        "sha256": file_sha256(directory / file),
        "parameters": sum(p.numel() for p in model.parameters()),
        "probe_log_density" if payload["kind"] == "velflow" else "probe_sq_error": probe_value(shipped),
    }
    manifest = _manifest(directory)
    manifest[name] = entry
    (directory / MANIFEST).write_text(json.dumps({"experts": manifest}, indent=1, sort_keys=False) + "\n")
    return ShippedExpert(name, entry["kind"], directory / file, entry["sha256"], entry)


def expert_path(name_or_path: str | Path) -> Path:
    """The checkpoint file of an expert given by shipped name ("ge-velflow"), by path, or by
    a pretrain folder (its expert.pt, as `load_expert_named` reads it)."""
    entry = find_shipped(str(name_or_path))
    if entry is not None:
        return entry.path
    path = Path(name_or_path)
    return path / "expert.pt" if str(name_or_path) and path.is_dir() else path


def load_expert_named(name_or_path: str | Path, kind: str | None = None) -> tuple[nn.Module, Path]:
    """(float32 model in eval mode, its file) of an expert named by shipped name
    ("ge-velflow", checksum-verified) or by a checkpoint file or pretrain folder
    (its expert.pt); ConfigError for a missing file or a kind other than `kind`."""
    entry = find_shipped(str(name_or_path))
    if entry is not None:
        if kind is not None and entry.kind != kind:
            raise ConfigError(f"shipped expert {entry.name!r} is a {entry.kind} expert, not {kind}")
        return load_shipped(entry.name), entry.path
    path = Path(name_or_path)
    path = path / "expert.pt" if path.is_dir() else path
    if not path.is_file():
        raise ConfigError(f"no shipped expert or checkpoint {str(name_or_path)!r}")
    return load_expert(path, expect_kind=kind).float(), path


def load_shipped_file(path: Path, kind: str) -> nn.Module:
    """A shipped (fp16) file as a float32 model in eval mode."""
    return load_expert(path, expect_kind=kind).float()
