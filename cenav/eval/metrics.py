"""Evaluation metrics: success rate and SPL, per level and averaged (paper "Evaluation Metrics").

References: P. Anderson et al., "On Evaluation of Embodied Navigation Agents", 2018 (SPL).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

__all__ = [
    "LevelSummary",
    "level_metric_names",
    "metrics_dict",
    "spl",
    "success_rate",
    "summarise_levels",
]


def success_rate(success: ArrayLike) -> float:
    """SR = (1/N) Σ_i S_i over N episodes; `success` is (N,) bool. NaN when N = 0."""
    s = np.asarray(success, dtype=np.float64).reshape(-1)
    return float(s.mean()) if s.size else float("nan")


def spl(success: ArrayLike, shortest: ArrayLike, path_length: ArrayLike) -> float:
    """Success weighted by (normalised inverse) Path Length (Anderson et al. 2018).

    SPL = (1/N) Σ_i S_i · ℓ_i / max(p_i, ℓ_i)

    Args:
        success: (N,) bool S_i.
        shortest: (N,) ℓ_i, shortest collision-free path length from start to goal [m].
        path_length: (N,) p_i, length of the path the agent actually travelled [m].

    Returns:
        SPL in [0, 1]; NaN when N = 0.
    """
    s = np.asarray(success, dtype=np.float64).reshape(-1)
    ell = np.asarray(shortest, dtype=np.float64).reshape(-1)
    p = np.asarray(path_length, dtype=np.float64).reshape(-1)
    if not (s.shape == ell.shape == p.shape):
        raise ValueError(f"spl: shapes differ {s.shape}, {ell.shape}, {p.shape}")
    if s.size == 0:
        return float("nan")
    # Failed episodes contribute 0 whatever their lengths (avoid 0/0 when ℓ = p = 0).
    ratio = np.where(s > 0, ell / np.maximum(np.maximum(p, ell), 1e-12), 0.0)
    return float((s * ratio).mean())


def level_metric_names(num_obstacles: int) -> tuple[str, str]:
    """Metric names of one level, e.g. 100 -> ("sr_no100", "spl_no100") (docs/DESIGN.md §1 MLflow)."""
    return f"sr_no{num_obstacles}", f"spl_no{num_obstacles}"


@dataclass(frozen=True)
class LevelSummary:
    """SR / SPL of one difficulty level.

    Attributes:
        num_obstacles: N_o of the level.
        episodes: number of episodes N.
        successes: Σ S_i.
        collisions: episodes that ended in a collision.
        timeouts: episodes that ran out of time.
        sr: success rate.
        spl: SPL.
    """

    num_obstacles: int
    episodes: int
    successes: int
    collisions: int
    timeouts: int
    sr: float
    spl: float


def summarise_levels(
    level: ArrayLike,
    level_obstacles: Sequence[int],
    success: ArrayLike,
    collision: ArrayLike,
    shortest: ArrayLike,
    path_length: ArrayLike,
) -> list[LevelSummary]:
    """Per-level SR / SPL.

    Args:
        level: (N,) int index of each episode's level into `level_obstacles`.
        level_obstacles: N_o of each level, e.g. (100, 300, 500, 700).
        success: (N,) bool.
        collision: (N,) bool (an episode that neither succeeded nor collided timed out).
        shortest: (N,) ℓ_i [m].
        path_length: (N,) p_i [m].
    """
    lv = np.asarray(level).reshape(-1)
    s = np.asarray(success, dtype=bool).reshape(-1)
    c = np.asarray(collision, dtype=bool).reshape(-1)
    ell = np.asarray(shortest, dtype=np.float64).reshape(-1)
    p = np.asarray(path_length, dtype=np.float64).reshape(-1)
    out = []
    for i, n_o in enumerate(level_obstacles):  # a handful of levels, not a hot path
        m = lv == i
        out.append(
            LevelSummary(
                num_obstacles=int(n_o),
                episodes=int(m.sum()),
                successes=int(s[m].sum()),
                collisions=int((c[m] & ~s[m]).sum()),
                timeouts=int((~c[m] & ~s[m]).sum()),
                sr=success_rate(s[m]),
                spl=spl(s[m], ell[m], p[m]),
            )
        )
    return out


def metrics_dict(levels: Sequence[LevelSummary]) -> dict[str, float]:
    """Flat metric dict: `sr_no<N_o>`, `spl_no<N_o>` per level and their means `msr`, `mspl`.

    mSR = (1/L) Σ_l SR_l and mSPL = (1/L) Σ_l SPL_l over the L levels (paper Table
    tab:main_results reports the mean over the four levels).
    """
    out: dict[str, float] = {}
    for lv in levels:
        sr_name, spl_name = level_metric_names(lv.num_obstacles)
        out[sr_name] = lv.sr
        out[spl_name] = lv.spl
    out["msr"] = float(np.mean([lv.sr for lv in levels])) if levels else float("nan")
    out["mspl"] = float(np.mean([lv.spl for lv in levels])) if levels else float("nan")
    return out
