"""Diagnostics of a stage-1 expert against its own data (docs/DESIGN.md §3 "The expert").

Questions the GE-only failures raise: does the expert propose commands that DWA would not
keep near obstacles? How much of the data is near obstacles at all? Each is measured on
held-out states of the dataset:
- `near_share`: share of states whose nearest scan return is within `near` [m];
- safety of a command from the scan alone: a constant-velocity rollout of 1 s (DWA's
  horizon, Table tab:dwa_params) is *unsafe* when it comes within the agent's 0.2 m of a
  scan return (ray end points closer than the scan range: R = 144 obstacle points per
  state, the only geometry the expert sees). The same test is applied to DWA's kept
  commands of the state (the reference) and to `samples` expert commands per state at
  each temperature;
- held-out NLL (VelFlow) of the kept commands, split near / far;
- the copycat test: per state, |expert mean command - mean kept command| per axis (the
  expert's `samples` at T = 1; the regression's output) against |current velocity - mean
  kept command|. DWA's kept set lies in a dynamic window around the current velocity, so
  copying the velocity already comes close; an expert that reads its scan must beat it.
"""

from __future__ import annotations

import math

import numpy as np
import torch
from torch import Tensor, nn

from cenav.expert.dataset import ShardedDataset
from cenav.expert.dwa import rollout

__all__ = ["expert_diagnostics", "unsafe_by_scan"]


def unsafe_by_scan(
    scan: Tensor, commands: Tensor, radius: float = 0.2, horizon: float = 1.0, dt: float = 0.1,
    scan_range: float = 4.0,
) -> Tensor:
    """(E, C) bool: the 1 s constant-velocity rollout of command c (E, C, 3) comes within
    `radius` [m] of a scan return of scan (E, R) (ray i at body angle 2 pi i / R)."""
    E, R = scan.shape
    ang = 2 * math.pi * torch.arange(R, dtype=scan.dtype) / R
    hit = scan < scan_range - 1e-3  # (E, R)
    pts = torch.stack((scan * torch.cos(ang), scan * torch.sin(ang)), -1)  # (E, R, 2) body frame
    traj = rollout(torch.zeros(E, 3, dtype=scan.dtype), commands.to(scan.dtype), dt, round(horizon / dt))
    d = torch.cdist(traj[..., :2].reshape(E, -1, 2), pts)  # (E, C*T, R)
    d = torch.where(hit[:, None, :], d, torch.inf)
    return (d.amin(-1).reshape(E, commands.shape[1], -1) < radius).any(-1)


def expert_diagnostics(
    model: nn.Module,
    dataset: ShardedDataset,
    shards: list[int],
    num_states: int = 2000,
    samples: int = 16,
    temperatures: tuple[float, ...] = (1.0, 0.5, 0.0),
    near: float = 1.0,
    seed: int = 0,
) -> dict[str, object]:
    """The measurements of the module docstring on `num_states` random states of `shards`.

    Returns a JSON-ready dict: {"states", "near_threshold_m", "near_share", "kept_unsafe"
    {"near", "far"}, "samples_unsafe" {"T=1.0": {"near", "far"}, ...}, "nll" {"near",
    "far"} (VelFlow only), "mean_kept_per_state", "kept_mean_error" {"expert", "copy_velocity"}
    each {"near", "far"}: mean absolute error per axis (vx, vy, vyaw)}.
    """
    rng = np.random.default_rng(seed)
    scans, states, kept = [], [], []
    per_shard = max(1, num_states // len(shards))
    for i in shards:  # a few held-out shards
        a = dataset.shard(i)
        rows = np.sort(rng.choice(a.scan.shape[0], size=min(per_shard, a.scan.shape[0]), replace=False))
        order = np.argsort(a.action_state, kind="stable")
        first = np.searchsorted(a.action_state[order], rows)
        last = np.searchsorted(a.action_state[order], rows, side="right")
        scans.append(np.asarray(a.scan[rows], dtype=np.float32))
        states.append(np.asarray(a.state[rows], dtype=np.float32))
        kept += [np.asarray(a.action[order[f:e]]) for f, e in zip(first, last, strict=True)]
    scan = torch.from_numpy(np.concatenate(scans))
    state = torch.from_numpy(np.concatenate(states))
    is_near = scan.amin(1) < near
    C = max(k.shape[0] for k in kept)
    pad = torch.zeros(len(kept), C, 3)
    valid = torch.zeros(len(kept), C, dtype=torch.bool)
    for j, k in enumerate(kept):  # reporting only: pack the ragged kept sets once
        pad[j, : k.shape[0]] = torch.from_numpy(k)
        valid[j, : k.shape[0]] = True

    def share(mask: Tensor, where: Tensor) -> float:
        return float(mask[where].float().mean()) if bool(where.any()) else float("nan")

    kept_unsafe = unsafe_by_scan(scan, pad)
    kept_rate = (kept_unsafe & valid).sum(1).float() / valid.sum(1).float()
    out: dict[str, object] = {
        "states": int(scan.shape[0]), "near_threshold_m": near,
        "near_share": float(is_near.float().mean()),
        "mean_kept_per_state": float(valid.sum(1).float().mean()),
        "kept_unsafe": {"near": share(kept_rate, is_near), "far": share(kept_rate, ~is_near)},
        "samples_unsafe": {},
    }
    kept_mean = (pad * valid[..., None]).sum(1) / valid.sum(1, keepdim=True).float()  # (E, 3)

    def axis_error(pred: Tensor) -> dict[str, list[float]]:
        err = (pred - kept_mean).abs()  # (E, 3)
        return {k: err[w].mean(0).tolist() if bool(w.any()) else [float("nan")] * 3
                for k, w in (("near", is_near), ("far", ~is_near))}

    with torch.no_grad():
        torch.manual_seed(seed)
        expert_mean = model.sample(scan, state, n=samples).mean(1)  # (E, 3) at the model's own rule
        out["kept_mean_error"] = {"expert": axis_error(expert_mean), "copy_velocity": axis_error(state[:, 3:6])}
        for t in temperatures:  # a few sampling rules
            kwargs = {"temperature": t} if getattr(model, "kind", "") == "velflow" else {}
            torch.manual_seed(seed)
            cmd = model.sample(scan, state, n=samples, **kwargs)
            rate = unsafe_by_scan(scan, cmd).float().mean(1)
            out["samples_unsafe"][f"T={t:g}"] = {"near": share(rate, is_near), "far": share(rate, ~is_near)}
            if getattr(model, "kind", "") != "velflow":
                break
        if getattr(model, "kind", "") == "velflow":
            E = scan.shape[0]
            flat = pad[valid]
            owner = torch.arange(E)[:, None].expand(E, C)[valid]
            lp = torch.cat([
                model.log_prob(flat[b : b + 8192], scan[owner[b : b + 8192]], state[owner[b : b + 8192]])
                for b in range(0, flat.shape[0], 8192)
            ])
            near_pair = is_near[owner]
            out["nll"] = {
                "near": float(-lp[near_pair].mean()) if bool(near_pair.any()) else float("nan"),
                "far": float(-lp[~near_pair].mean()) if bool((~near_pair).any()) else float("nan"),
            }
    return out
