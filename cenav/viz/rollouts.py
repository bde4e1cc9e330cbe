"""RolloutSet: the episodes of one evaluation (or validation) run, as the viewer replays them.

On disk a run folder holds `trajectories.npz` (written by the evaluation next to
`report.json`) with these arrays:

    poses      (N, T, 3) float32  x [m], y [m], yaw [rad] per control step
    lengths    (N,)      int      valid steps of each episode (<= T)
    outcomes   (N,)      int8     cenav.eval.outcome.Outcome codes
    goals      (N, 2)    float32  goal (x, y) [m]
    world_idx  (N,)      int      which world each episode ran in
    levels     (N,)      int      suite level of each episode (e.g. N_o); optional
    boxes (W, B, 5), valid (W, B), extent (W, 2)  the worlds (cenav.world.World fields)
    dt         ()        float    control step [s]; optional, default 0.1

The evaluation's own format (`cenav.eval.runner.EvalReport.save`) is read too:
`trajectories (N, T+1, 3) float16, steps, outcome, level` beside a `report.json` naming the
suite; worlds and goals then come from that suite (`cenav.viz.run_report.report_suite`: a
built-in suite by name and version, or a user world's suite rebuilt from the world and pairs
files in the run folder).
"""

from __future__ import annotations

import zipfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from cenav.errors import ConfigError
from cenav.world.world import World

__all__ = ["TRAJECTORIES_FILE", "RolloutSet", "find_runs", "load_rollouts"]

TRAJECTORIES_FILE = "trajectories.npz"
_REQUIRED = ("poses", "lengths", "outcomes", "goals", "world_idx", "boxes", "valid", "extent")


@dataclass(frozen=True)
class RolloutSet:
    """N episodes of T steps (padded) in W worlds.

    Attributes:
        world: the W worlds the episodes ran in.
        poses: (N, T, 3) x, y [m], yaw [rad]; rows past `lengths` repeat the last pose.
        lengths: (N,) valid steps per episode.
        outcomes: (N,) Outcome codes.
        goals: (N, 2) [m].
        world_idx: (N,) world of each episode.
        levels: (N,) suite level per episode (0 when unknown).
        dt: control step [s] (paper: 0.1 s).
    """

    world: World
    poses: np.ndarray
    lengths: np.ndarray
    outcomes: np.ndarray
    goals: np.ndarray
    world_idx: np.ndarray
    levels: np.ndarray
    dt: float = 0.1  # [s] SimParams.dt

    @property
    def num_episodes(self) -> int:
        return int(self.poses.shape[0])

    @property
    def num_steps(self) -> int:
        return int(self.poses.shape[1])

    def pose_at(self, step: int, episodes: np.ndarray | None = None) -> np.ndarray:
        """Poses (M, 3) at `step` of the chosen episodes (all when None); an episode that
        already ended stays at its last pose: index = min(step, length - 1)."""
        idx = np.arange(self.num_episodes) if episodes is None else np.asarray(episodes)
        t = np.minimum(step, np.maximum(self.lengths[idx] - 1, 0))
        return self.poses[idx, t]

    def path_xy(self, episodes: np.ndarray | None = None) -> np.ndarray:
        """Floor points (M, 2) [m] of the chosen episodes (all when None): every valid pose
        (step < length) and each goal, e.g. to frame them with the camera."""
        idx = np.arange(self.num_episodes) if episodes is None else np.asarray(episodes, np.int64).reshape(-1)
        valid = np.arange(self.num_steps) < self.lengths[idx, None]  # (E, T)
        return np.concatenate([self.poses[idx][valid][:, :2], self.goals[idx]]).astype(np.float32)

    def select(self, mask: np.ndarray) -> RolloutSet:
        """Episodes where `mask` (N,) is true (the worlds are kept whole)."""
        m = np.asarray(mask, dtype=bool)
        return RolloutSet(
            self.world, self.poses[m], self.lengths[m], self.outcomes[m], self.goals[m],
            self.world_idx[m], self.levels[m], self.dt,
        )

    def save(self, folder: Path) -> Path:
        """Write `folder/trajectories.npz` in the format of the module docstring."""
        folder = Path(folder)
        folder.mkdir(parents=True, exist_ok=True)
        path = folder / TRAJECTORIES_FILE
        np.savez_compressed(
            path,
            poses=self.poses.astype(np.float32), lengths=self.lengths, outcomes=self.outcomes,
            goals=self.goals.astype(np.float32), world_idx=self.world_idx, levels=self.levels,
            boxes=self.world.boxes.cpu().numpy(), valid=self.world.valid.cpu().numpy(),
            extent=self.world.extent.cpu().numpy(), dt=np.float32(self.dt),
        )
        return path


def load_rollouts(folder: Path | str) -> RolloutSet:
    """Read a run folder's `trajectories.npz` (or the .npz file itself).

    Raises:
        ConfigError: the file is missing or lacks one of the arrays (named in the message).
    """
    path = Path(folder)
    if path.is_dir():
        path = path / TRAJECTORIES_FILE
    if not path.is_file():
        raise ConfigError(f"no rollouts at {path} (expected {TRAJECTORIES_FILE})")
    try:
        with np.load(path) as data:  # allow_pickle stays False: a rollouts file holds plain arrays
            arrays = {k: data[k] for k in data.files}
    except (OSError, ValueError, EOFError, zipfile.BadZipFile) as exc:
        raise ConfigError(f"{path}: not a readable rollouts file (an .npz of plain arrays); "
                          f"it is damaged or was written by something else ({type(exc).__name__})") from None
    if "trajectories" in arrays and "poses" not in arrays:
        return _load_eval_report(path, arrays)
    missing = [k for k in _REQUIRED if k not in arrays]
    if missing:
        raise ConfigError(f"{path}: missing arrays {', '.join(missing)}")
    n = len(arrays["poses"])
    world = World(
        boxes=torch.as_tensor(arrays["boxes"], dtype=torch.float32),
        valid=torch.as_tensor(arrays["valid"], dtype=torch.bool),
        extent=torch.as_tensor(arrays["extent"], dtype=torch.float32),
    )
    return RolloutSet(
        world=world,
        poses=arrays["poses"].astype(np.float32),
        lengths=arrays["lengths"].astype(np.int64),
        outcomes=arrays["outcomes"].astype(np.int8),
        goals=arrays["goals"].astype(np.float32),
        world_idx=arrays["world_idx"].astype(np.int64),
        levels=arrays.get("levels", np.zeros(n, np.int64)).astype(np.int64),
        dt=float(arrays.get("dt", 0.1)),
    )


def _load_eval_report(path: Path, arrays: dict[str, np.ndarray]) -> RolloutSet:
    """Rollouts saved by `EvalReport.save`: worlds and goals of the suite that report.json
    records (`cenav.viz.run_report.report_suite`: a built-in suite, or a user world's suite
    rebuilt from the files beside it)."""
    from cenav.viz.run_report import read_report, report_suite

    suite = report_suite(path.parent, read_report(path.parent))
    level = arrays["level"].astype(np.int64)
    if len(level) > suite.num_pairs:
        raise ConfigError(f"{path}: {len(level)} episodes, but suite '{suite.name}' has {suite.num_pairs} pairs")
    return RolloutSet(
        world=suite.world(),
        poses=arrays["trajectories"].astype(np.float32),
        lengths=arrays["steps"].astype(np.int64) + 1,  # poses valid for indices 0..steps[i]
        outcomes=arrays["outcome"].astype(np.int8),
        goals=suite.goal[: len(level)].astype(np.float32),
        world_idx=level,
        levels=np.asarray(suite.levels, np.int64)[level],
    )


def find_runs(root: Path | str | None) -> dict[str, Path]:
    """Run folders below `root` that hold rollouts: {folder name: folder}, newest first."""
    if root is None or not Path(root).is_dir():
        return {}
    files = sorted(Path(root).rglob(TRAJECTORIES_FILE), key=lambda p: p.stat().st_mtime, reverse=True)
    return {str(p.parent.relative_to(root)): p.parent for p in files}
