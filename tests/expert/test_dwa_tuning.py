"""DWA tuned to a robot: the motion model of the rollouts and the committed search."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest
import torch

from cenav.embodiments.profiles import builtin_profiles, get_profile
from cenav.expert.dwa import DWAParams, rollout
from cenav.expert.dwa_tuning import TUNED_DWA, DWATuning, dwa_params_for, tuning_grid

RESULTS = Path(__file__).resolve().parents[2] / "results" / "dwa_tuning"


def test_zero_response_and_latency_give_the_papers_constant_velocity_rollout() -> None:
    pose = torch.tensor([[1.0, 2.0, 0.3]])
    cand = torch.tensor([[[1.0, 0.2, 0.5], [0.0, 0.0, -1.0]]])
    plain = rollout(pose, cand, 0.1, 10)
    same = rollout(pose, cand, 0.1, 10, torch.tensor([[0.4, 0.0, 0.1]]), (0.0, 0.0, 0.0), 0.0)
    assert torch.allclose(plain, same)
    # straight line at 1 m/s for 1 s from yaw 0 ends 1 m ahead
    end = rollout(torch.zeros(1, 3), torch.tensor([[[1.0, 0.0, 0.0]]]), 0.1, 10)[0, 0, -1]
    assert torch.allclose(end, torch.tensor([1.0, 0.0, 0.0]), atol=1e-6)


def test_lagged_rollout_follows_the_first_order_response_step_by_step() -> None:
    dt, tau, steps = 0.1, 0.3, 10
    v0 = torch.tensor([[0.0, 0.0, 0.0]])
    c = torch.tensor([[[1.0, 0.0, 0.0]]])
    traj = rollout(torch.zeros(1, 3), c, dt, steps, v0, (tau, tau, tau), 0.0)
    # hand-rolled: v_k = c + (v0 - c) e^{-(k+1) dt / tau}; x_{k+1} = x_k + v_k dt
    x, xs = 0.0, []
    for k in range(steps):
        v = 1.0 - math.exp(-(k + 1) * dt / tau)
        x += v * dt
        xs.append(x)
    assert torch.allclose(traj[0, 0, :, 0], torch.tensor(xs), atol=1e-6)
    assert float(traj[0, 0, -1, 0]) < 1.0  # the lag makes it fall short of the ideal 1 m


def test_latency_starts_the_rollout_where_the_current_velocity_carries_the_robot() -> None:
    v0 = torch.tensor([[1.0, 0.0, 0.0]])
    stop = torch.zeros(1, 1, 3)
    traj = rollout(torch.zeros(1, 3), stop, 0.1, 5, v0, (0.0, 0.0, 0.0), 0.06)
    assert torch.allclose(traj[0, 0, :, 0], torch.full((5,), 0.06), atol=1e-6)


def test_tuned_params_take_radius_margin_cap_and_the_controllers_lag() -> None:
    go2 = get_profile("go2")
    p = dwa_params_for(go2, DWATuning(safety_margin=0.15, speed_cap=1.0, motion_model=True))
    assert p.robot_radius == pytest.approx(go2.radius + 0.15)
    assert (p.max_speed, p.min_speed) == (1.0, -1.0)
    assert p.latency == go2.controller.latency
    assert p.response_time == pytest.approx(0.5 * (go2.controller.time_constant.vx + go2.controller.time_constant.vy))
    plain = dwa_params_for(go2, DWATuning(motion_model=False, controller_accel=False))
    assert (plain.latency, plain.response_time, plain.max_accel) == (0.0, 0.0, DWAParams().max_accel)
    assert dwa_params_for(None) == DWAParams()  # the ideal agent keeps Table tab:dwa_params


def test_grid_holds_the_untuned_references_and_every_knob_combination() -> None:
    grid = tuning_grid()
    assert len(grid) == len(set(grid)) == 3 + 3 * 2
    assert sum(not t.motion_model for t in grid) == 2


@pytest.mark.parametrize("robot", sorted(TUNED_DWA))
def test_each_tuned_entry_is_the_best_row_of_its_committed_search(robot: str) -> None:
    result = json.loads((RESULTS / f"{robot}.json").read_text())
    assert DWATuning(**result["best"]) == TUNED_DWA[robot]
    best = max(result["rows"], key=lambda r: r["msr"])
    assert best["msr"] == max(r["msr"] for r in result["rows"])
    assert result["suite"] == "dwa-tune"  # never the evaluation suite


def test_go2_has_a_searched_tuning() -> None:
    assert "go2" in TUNED_DWA and set(TUNED_DWA) <= set(builtin_profiles())
