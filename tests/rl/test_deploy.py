"""Deployed stack: TorchScript export matches eager and keeps sampling a fresh v_ref."""

import torch

from cenav.embodiments.plant import VelocityLimits
from cenav.models.checkpoint import build_expert
from cenav.models.encoder import EncoderParams
from cenav.models.velflow import VelFlowParams
from cenav.rl.deploy import DeployedPolicy, export_policy, measure_latency
from cenav.rl.refiner import ActorCritic, RefinerParams

LIM = VelocityLimits(1.5, 1.0, 1.57)
SMALL = EncoderParams(channels=(4, 8, 8), hidden=32, embed_dim=32)


def _obs(n: int):
    torch.manual_seed(1)
    state = torch.zeros(n, 7)
    state[:, 0], state[:, 6] = 1.0, 5.0
    return torch.rand(n, 144) * 4, state


def test_export_without_expert_matches_eager(tmp_path):
    refiner = ActorCritic(LIM, RefinerParams(encoder=SMALL, use_reference=False))
    policy = DeployedPolicy(refiner, None)
    path = export_policy(policy, tmp_path / "p.ts")
    loaded = torch.jit.load(str(path))
    scan, state = _obs(5)
    torch.testing.assert_close(loaded(scan, state), policy.act(scan, state))


def test_export_with_velflow_samples_fresh_reference_and_respects_limits(tmp_path):
    expert = build_expert("velflow", VelFlowParams(num_layers=2, hidden=32, encoder=SMALL))
    refiner = ActorCritic(LIM, RefinerParams(encoder=SMALL))
    with torch.no_grad():  # make the refiner follow v_ref strongly so z matters
        refiner.actor[-1].weight.normal_(0, 1.0)
    policy = DeployedPolicy(refiner, expert)
    loaded = torch.jit.load(str(export_policy(policy, tmp_path / "p.ts")))
    scan, state = _obs(6)
    a, b = loaded(scan, state), loaded(scan, state)
    assert a.shape == (6, 3)
    assert not torch.allclose(a, b)  # a new z per call
    assert (a.abs() <= LIM.as_tensor() + 1e-5).all()
    lat = measure_latency(loaded, repeats=5, warmup=2)
    assert 0 < lat["min_ms"] <= lat["median_ms"] <= lat["p90_ms"]
