"""Expert checkpoints: one file holding kind, architecture parameters and weights."""

from __future__ import annotations

import dataclasses
import os
import pickle
import zipfile
from pathlib import Path
from typing import Any

import torch
from torch import nn

from cenav.errors import ConfigError
from cenav.models.diffusion import DiffusionExpert, DiffusionParams
from cenav.models.encoder import EncoderParams
from cenav.models.regression import RegressionExpert, RegressionParams
from cenav.models.velflow import VelFlow, VelFlowParams

__all__ = ["CHECKPOINT_FORMAT", "build_expert", "load_expert", "load_expert_file", "save_expert"]

CHECKPOINT_FORMAT = 1

_FACTORIES: dict[str, tuple[type[nn.Module], type]] = {
    "velflow": (VelFlow, VelFlowParams),
    "regression": (RegressionExpert, RegressionParams),
    "diffusion": (DiffusionExpert, DiffusionParams),
}


def _params_from_dict(cls: type, values: dict[str, Any]) -> Any:
    """Rebuild a frozen params dataclass (with its nested EncoderParams) from a dict."""
    values = dict(values)
    if "encoder" in values:
        enc = {k: tuple(v) if isinstance(v, list) else v for k, v in values["encoder"].items()}
        values["encoder"] = EncoderParams(**enc)
    values = {k: tuple(v) if isinstance(v, list) else v for k, v in values.items()}
    return cls(**values)


def build_expert(kind: str, params: Any = None) -> nn.Module:
    """A freshly initialised expert of `kind` ("velflow" | "regression" | "diffusion")."""
    if kind not in _FACTORIES:
        raise ConfigError(f"unknown expert kind {kind!r}; choose one of {sorted(_FACTORIES)}")
    model_cls, params_cls = _FACTORIES[kind]
    return model_cls(params if params is not None else params_cls())


def save_expert(path: Path | str, model: nn.Module, extra: dict[str, Any] | None = None) -> Path:
    """Write `model` (kind, params, state_dict) and `extra` metadata atomically to `path`."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    payload = {
        "format": CHECKPOINT_FORMAT,
        "kind": model.kind,
        "params": dataclasses.asdict(model.params),
        "state_dict": model.state_dict(),
        "extra": extra or {},
    }
    tmp = path.with_name(path.name + ".tmp")
    torch.save(payload, tmp)
    os.replace(tmp, path)
    return path


def load_expert_file(path: Path | str) -> dict[str, Any]:
    """The raw checkpoint dict of `path`; ConfigError if missing, unreadable or not an expert."""
    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"expert checkpoint {path} does not exist")
    try:
        payload = torch.load(path, map_location="cpu", weights_only=True)
    except (RuntimeError, EOFError, OSError, pickle.UnpicklingError, zipfile.BadZipFile) as exc:
        raise ConfigError(f"expert checkpoint {path} is corrupt or unreadable: {exc}") from exc
    if not isinstance(payload, dict) or "kind" not in payload or "state_dict" not in payload:
        raise ConfigError(f"{path} is not a CE-Nav expert checkpoint (no 'kind'/'state_dict')")
    return payload


def load_expert(
    path: Path | str, expect_kind: str | None = None, device: torch.device | str = "cpu"
) -> nn.Module:
    """Load an expert saved by `save_expert`, in eval mode on `device`.

    Raises ConfigError when the file is missing/corrupt or holds another kind than
    `expect_kind` (e.g. a regression checkpoint where a VelFlow is required).
    """
    payload = load_expert_file(path)
    kind = payload["kind"]
    if expect_kind is not None and kind != expect_kind:
        raise ConfigError(
            f"{path} holds a {kind!r} expert, but a {expect_kind!r} expert is required"
        )
    if kind not in _FACTORIES:
        raise ConfigError(f"{path}: unknown expert kind {kind!r}")
    params_cls = _FACTORIES[kind][1]
    try:
        model = build_expert(kind, _params_from_dict(params_cls, payload["params"]))
        model.load_state_dict(payload["state_dict"])
    except (TypeError, RuntimeError) as exc:
        raise ConfigError(f"{path}: checkpoint does not match the {kind} architecture: {exc}") from exc
    return model.to(device).eval()
