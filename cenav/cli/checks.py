"""Checks of option values that several local commands share (`--seed`, `--device`).

Each raises `cenav.errors.ConfigError` naming the flag, so `cenav-cli` prints one
`error: ...` line and exits with status 2 (cenav/cli/main.py) before any work starts.
"""

from __future__ import annotations

from cenav.errors import ConfigError

__all__ = ["MAX_SEED", "available_devices", "check_device", "check_seed"]

MAX_SEED = 2**31 - 1  # the service's range of a seed (server/schemas.py `Seed`: 0 <= seed <= 2^31 - 1)


def check_seed(seed: int, flag: str = "--seed") -> None:
    """ConfigError unless 0 <= seed <= MAX_SEED (the range the service accepts)."""
    if not 0 <= seed <= MAX_SEED:
        raise ConfigError(f"{flag} must be in [0, {MAX_SEED}], got {seed}")


def available_devices() -> list[str]:
    """The torch devices of this machine: "cpu", then "cuda", "cuda:0", ... when
    `torch.cuda.is_available()`, and "mps" when `torch.backends.mps.is_available()`."""
    import torch

    devices = ["cpu"]
    if torch.cuda.is_available():
        devices += ["cuda", *(f"cuda:{i}" for i in range(torch.cuda.device_count()))]
    if torch.backends.mps.is_available():
        devices.append("mps")
    return devices


def check_device(device: str, flag: str = "--device") -> None:
    """ConfigError unless `device` is a torch device this machine has (`available_devices`;
    "cpu:N" counts as cpu): an unknown string, or cuda where this torch sees no GPU, is
    refused naming the flag and the devices there are."""
    import torch

    available = available_devices()
    try:
        dev = torch.device(device)
    except RuntimeError:
        raise ConfigError(f"{flag} {device!r} is not a torch device; available: {', '.join(available)}") from None
    if dev.type == "cpu" or str(dev) in available:
        return
    why = " (torch.cuda.is_available() is false)" if dev.type == "cuda" and not torch.cuda.is_available() else ""
    raise ConfigError(f"{flag} {device!r} is not available on this machine{why}; available: {', '.join(available)}")
