"""Expert diagnostics: the scan-only safety test on hand-made scans, and the report's shape."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import torch
from typer.testing import CliRunner

from cenav.cli.main import _app
from cenav.expert.dataset import ShardedDataset
from cenav.expert.diagnostics import expert_diagnostics, unsafe_by_scan
from cenav.models.checkpoint import build_expert, save_expert
from cenav.models.encoder import EncoderParams
from cenav.models.velflow import VelFlowParams

SMALL = VelFlowParams(num_layers=2, hidden=16, encoder=EncoderParams(channels=(4, 4, 4), hidden=16, embed_dim=16))


def test_a_command_towards_a_return_within_its_1s_reach_is_unsafe() -> None:
    scan = torch.full((1, 144), 4.0)
    scan[0, 0] = 1.0  # one return 1 m straight ahead (ray 0 at angle 0)
    cmds = torch.tensor([[[1.0, 0.0, 0.0], [0.7, 0.0, 0.0], [0.0, 0.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]])
    # 1 s at 1.0 m/s reaches x = 1.0 (inside 0.2 m of the return); 0.7 m/s stops at 0.7 m,
    # 0.3 m short: safe; standing, reversing and strafing never come within 0.2 m
    assert unsafe_by_scan(scan, cmds).tolist() == [[True, False, False, False, False]]
    assert not unsafe_by_scan(torch.full((1, 144), 4.0), cmds).any()  # no return: all safe


def test_diagnostics_report_shares_and_nll_on_the_tiny_dataset(tiny_dataset: Path, tmp_path: Path) -> None:
    ds = ShardedDataset(tiny_dataset)
    torch.manual_seed(0)
    model = build_expert("velflow", SMALL).eval()
    out = expert_diagnostics(model, ds, [0], num_states=50, samples=4, temperatures=(1.0, 0.0))
    assert out["states"] == 50 and 0.0 <= out["near_share"] <= 1.0
    assert set(out["samples_unsafe"]) == {"T=1", "T=0"} and set(out["nll"]) == {"near", "far"}
    assert out["mean_kept_per_state"] >= 1.0
    err = out["kept_mean_error"]
    assert set(err) == {"expert", "copy_velocity"} and all(len(v) == 3 for e in err.values() for v in e.values())
    # copying the velocity: by hand from the stored states and kept sets of the same rows
    a = ds.shard(0)
    rows = np.sort(np.random.default_rng(0).choice(a.scan.shape[0], size=50, replace=False))
    order = np.argsort(a.action_state, kind="stable")
    kept_mean = np.stack([a.action[order][np.searchsorted(a.action_state[order], r):
                                          np.searchsorted(a.action_state[order], r, side="right")].mean(0) for r in rows])
    copy = np.abs(a.state[rows, 3:6] - kept_mean)
    near = np.asarray(a.scan[rows], dtype=np.float32).min(1) < 1.0
    if near.any():
        assert np.allclose(err["copy_velocity"]["near"], copy[near].mean(0), atol=1e-5)
    assert np.allclose(err["copy_velocity"]["far"], copy[~near].mean(0), atol=1e-5)
    ckpt = save_expert(tmp_path / "expert.pt", model, extra={})
    result = CliRunner().invoke(_app, ["expert", "diagnose", "--expert", str(ckpt), "--dataset", str(tiny_dataset),
                                       "--states", "20", "--samples", "2", "--temperatures", "1.0", "--json"])
    assert result.exit_code == 0, result.output
    report = json.loads(result.output)
    assert report["kind"] == "velflow" and report["states"] == 20 and list(report["samples_unsafe"]) == ["T=1"]
