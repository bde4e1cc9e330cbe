"""Which arithmetic the CPU runs natively, and the autocast that follows from it.

bf16 autocast pays on a CPU whose oneDNN has native bf16 kernels (AVX-512 BF16 or AMX
tiles): there the PPO update and the expert's sampling run ~2.4x and ~1.5x faster than
fp32. Without them oneDNN emulates bf16, and the same autocast is 6-14x *slower* than
fp32 (a 6,144 x 583 -> 256 linear layer: 36 ms fp32, 229 ms bf16; a 16 -> 32 channel
conv: 35 ms against 493 ms; one thread of an AVX2-only AMD EPYC). A `bf16` flag in a
config therefore means "bf16 where it is native"; `bf16_autocast` applies that rule
(docs/DESIGN.md §5, "bf16 only where the CPU has it").
"""

from __future__ import annotations

import contextlib
import functools

import torch

__all__ = ["amx_available", "bf16_autocast", "native_bf16", "uses_bf16"]


@functools.cache
def amx_available() -> bool:
    """Whether this CPU has AMX bf16 tiles (torch's own probe; False where it has none)."""
    probe = getattr(torch.cpu, "_is_amx_tile_supported", None)
    return bool(probe()) if probe is not None else False


@functools.cache
def native_bf16() -> bool:
    """Whether oneDNN runs bf16 natively on this CPU (AVX-512 BF16 or AMX); its own probe,
    `torch.ops.mkldnn._is_mkldnn_bf16_supported`, else torch's CPU feature probes."""
    try:
        return bool(torch.ops.mkldnn._is_mkldnn_bf16_supported())
    except (AttributeError, RuntimeError):
        probe = getattr(torch.cpu, "_is_avx512_bf16_supported", None)
        return amx_available() or (bool(probe()) if probe is not None else False)


def uses_bf16(requested: bool, device: torch.device | str) -> bool:
    """Whether a computation asked to run in bf16 (`requested`) does so on `device`: on a
    CPU only with native bf16 (`native_bf16`), on an accelerator always."""
    if not requested:
        return False
    return torch.device(device).type != "cpu" or native_bf16()


def bf16_autocast(requested: bool, device: torch.device | str) -> contextlib.AbstractContextManager:
    """`torch.autocast(device type, bfloat16)` when `uses_bf16(requested, device)`, else a
    no-op context (the computation stays fp32)."""
    if uses_bf16(requested, device):
        return torch.autocast(torch.device(device).type, dtype=torch.bfloat16)
    return contextlib.nullcontext()
