"""Fixtures of the viewer tests: one torch thread (the CI box is 2 shared cores), a free port and
the run folder of a real evaluation on a user world."""

from __future__ import annotations

import json
import socket
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
import torch


@pytest.fixture(autouse=True)
def one_torch_thread() -> Iterator[None]:
    """Small batched kernels run ~20x faster on one thread than on two contended ones."""
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)


@pytest.fixture
def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def evaluate_user_world(out: Path, world: str, resolution: float | None = None) -> Path:
    """A real evaluation on a user world into `out` (`<jobs dir>/<id>/out/`), laid out the way
    the service's evaluate job leaves it: the world file, pairs.json and robot_myjson.yaml
    (a user robot named "myjson") beside report.json and trajectories.npz. DWA, two pairs
    around one box in the middle of the 10 x 10 m world: about a second."""
    import yaml

    from cenav.embodiments.profiles import get_profile, profile_to_dict
    from cenav.eval.runner import EvalRequest, run_evaluation

    out.mkdir(parents=True, exist_ok=True)
    if world.endswith(".json"):
        (out / world).write_text(json.dumps({"extent": [10, 10], "boxes": [[5.0, 5.0, 1.0, 1.0, 0.0]]}))
    else:  # a 20 x 20 grid of 0.5 m cells with the same 2 x 2 m box
        grid = np.zeros((20, 20), bool)
        grid[8:12, 8:12] = True
        np.save(out / world, grid)
    (out / "pairs.json").write_text(json.dumps([{"start": [1, 1], "goal": [9, 9]},
                                                {"start": [1, 9], "goal": [9, 1], "yaw": 0.0}]))
    profile = {**profile_to_dict(get_profile("go2")), "name": "myjson"}
    (out / "robot_myjson.yaml").write_text(yaml.safe_dump(profile))
    request = EvalRequest(robot=str(out / "robot_myjson.yaml"), policy="dwa", world=str(out / world),
                          resolution=resolution, pairs=str(out / "pairs.json"))
    run_evaluation(request, out)
    return out


@pytest.fixture(scope="session")
def user_world_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """`<jobs dir>/j-user/out/` of an evaluation on the box world world.json (see
    `evaluate_user_world`); tests copy it before changing it."""
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        return evaluate_user_world(tmp_path_factory.mktemp("jobs") / "j-user" / "out", "world.json")
    finally:
        torch.set_num_threads(before)
