"""Decision-point modes: does an expert keep both detours around a centred obstacle? (Fig. fig:vis)"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import Tensor

from cenav.embodiments.ideal import DWA_LIMITS
from cenav.errors import ConfigError
from cenav.expert.dwa import DWAParams
from cenav.sim.observation import NUM_RAYS, SCAN_RANGE, Observation
from cenav.world.world import World

__all__ = [
    "Cluster",
    "DecisionPoint",
    "ModesReport",
    "decision_point_modes",
    "decision_point_observation",
    "dip_ratio",
    "dwa_kept_commands",
    "kept_set_modes",
    "lateral_intent",
    "two_modes",
]


@dataclass(frozen=True)
class DecisionPoint:
    """The scene: a robot facing one box squarely, goal straight behind it.

    Attributes:
        obstacle_distance: robot centre to the box's near face [m].
        obstacle_width: box side across the robot's heading [m].
        obstacle_depth: box side along the heading [m].
        goal_distance: robot to goal, straight ahead [m].
        speed: current forward speed vx [m/s].
    """

    obstacle_distance: float = 1.5
    obstacle_width: float = 1.0
    obstacle_depth: float = 0.4
    goal_distance: float = 4.0
    speed: float = 1.0  # [m/s] a typical DWA cruise (its speed gain pushes to 1.5)

    def validate(self) -> None:
        """ConfigError naming the bad field: the box and goal must fit the 12 m x 10 m scene
        (`decision_point_observation`), the goal lie behind the box, the speed in DWA's range."""
        if not 0.05 <= self.obstacle_width <= 9.0:
            raise ConfigError(f"box width must lie in [0.05, 9] m, got {self.obstacle_width}")
        if not 0.3 <= self.obstacle_distance <= 8.0:
            raise ConfigError(f"box distance must lie in [0.3, 8] m (beyond the 0.2 m robot), got {self.obstacle_distance}")
        if not 0.0 <= self.speed <= DWA_LIMITS.vx:
            raise ConfigError(f"speed must lie in [0, {DWA_LIMITS.vx:g}] m/s, got {self.speed}")
        if not self.obstacle_distance + self.obstacle_depth < self.goal_distance <= 9.5:
            raise ConfigError(f"goal must lie behind the box (> {self.obstacle_distance + self.obstacle_depth:g} m) "
                              f"and within 9.5 m, got {self.goal_distance}")


def decision_point_observation(scene: DecisionPoint = DecisionPoint()) -> tuple[Tensor, Tensor]:
    """(scan (1, 144), state (1, 7)) of `scene`, with the real ray-box scan of cenav.world.

    Robot at (2, 5) heading +x in a 12 m x 10 m world holding only the box.
    """
    obs = _scene_observation(scene)
    return obs.scan, obs.state


def _scene_observation(scene: DecisionPoint) -> Observation:
    x0, y0 = 2.0, 5.0
    box = torch.tensor([[[
        x0 + scene.obstacle_distance + scene.obstacle_depth / 2, y0,
        scene.obstacle_depth / 2, scene.obstacle_width / 2, 0.0,
    ]]])
    world = World(box, torch.ones(1, 1, dtype=torch.bool), torch.tensor([[12.0, 10.0]]))
    pos, yaw, idx = torch.tensor([[x0, y0]]), torch.zeros(1), torch.zeros(1, dtype=torch.long)
    scan = world.scan(pos, yaw, idx, NUM_RAYS, SCAN_RANGE)
    # state = (gx, gy, 0, vx, vy, vyaw, d): goal straight ahead
    state = torch.tensor([[1.0, 0.0, 0.0, scene.speed, 0.0, 0.0, scene.goal_distance]])
    return Observation(scan, state, torch.tensor([[x0, y0, 0.0]]), torch.tensor([[x0 + scene.goal_distance, y0]]),
                       torch.tensor([[scene.speed, 0.0, 0.0]]), world, idx)


def dwa_kept_commands(scene: DecisionPoint = DecisionPoint(), params: DWAParams | None = None) -> Tensor:
    """(K, 3) the commands DWA (the ideal agent's, Table tab:dwa_params) keeps at `scene`:
    the expert's training targets for this state (paper §3.3.1, delta = 0.1)."""
    from cenav.expert.dwa import DWAParams as _Params
    from cenav.expert.dwa import DWAPlanner

    plan = DWAPlanner(params or _Params()).plan(_scene_observation(scene))
    return plan.candidates[0][plan.keep[0]]


def lateral_intent(x: Tensor) -> Tensor:
    """Signed turn intent (...,) of commands (..., 3): vy / 1.5 + vyaw / 1.57 (> 0: left)."""
    return x[..., 1] / DWA_LIMITS.vy + x[..., 2] / DWA_LIMITS.vyaw


@dataclass(frozen=True)
class Cluster:
    """Samples on one side: weight (fraction of samples), centre (mean vx, vy, vyaw)."""

    name: str
    weight: float
    centre: tuple[float, float, float]

    @property
    def intent(self) -> float:
        """lateral_intent of the centre."""
        return float(lateral_intent(torch.tensor(self.centre)))


@dataclass(frozen=True)
class ModesReport:
    """Outcome of `decision_point_modes`.

    Attributes:
        rule: how samples were split.
        samples: number of expert samples.
        clusters: (left, right).
        dip_ratio: samples with |intent| < 0.1 divided by the fuller bin of width 0.2 on
            the emptier side (histogram of lateral_intent, bins centred on multiples of
            0.2); < 1 means fewer samples go straight than to either side (a dip).
        regression: the regression expert's single command, if one was given.
        data: the same split of DWA's kept set at this state (`dwa_kept_commands`), with
            `kept` its size: what the expert was trained to reproduce here.
    """

    rule: str
    samples: int
    clusters: tuple[Cluster, Cluster]
    dip_ratio: float
    regression: tuple[float, float, float] | None = None
    data: dict[str, float] | None = None

    @property
    def bimodal(self) -> bool:
        """Both clusters hold >= 25 % of the samples and the density dips between them
        (dip_ratio < 0.5; a symmetric unimodal spread has its peak in the middle)."""
        return two_modes(self.clusters[0].weight, self.dip_ratio)

    @property
    def regression_between(self) -> bool | None:
        """The regression command is closer to straight ahead (|intent|) than both centres
        and lies between them."""
        if self.regression is None:
            return None
        r = float(lateral_intent(torch.tensor(self.regression)))
        left, right = (c.intent for c in self.clusters)
        return right < r < left and abs(r) < min(abs(left), abs(right))

    def to_dict(self) -> dict[str, object]:
        """JSON-ready summary."""
        return {
            "rule": self.rule,
            "samples": self.samples,
            "clusters": [
                {"name": c.name, "weight": c.weight, "centre": list(c.centre), "intent": c.intent}
                for c in self.clusters
            ],
            "dip_ratio": self.dip_ratio,
            "regression": list(self.regression) if self.regression is not None else None,
            "bimodal": self.bimodal,
            "regression_between": self.regression_between,
            "dwa_kept": self.data,
        }


@torch.no_grad()
def decision_point_modes(
    expert: torch.nn.Module,
    n: int = 256,
    seed: int = 0,
    regression: torch.nn.Module | None = None,
    scene: DecisionPoint = DecisionPoint(),
) -> ModesReport:
    """Draw `n` commands from `expert` at the decision point and split them in two.

    Rule: left if lateral_intent = vy/1.5 + vyaw/1.57 > 0, else right. Each cluster's
    centre is the mean command of its samples, its weight the fraction of samples.
    """
    scan, state = decision_point_observation(scene)
    torch.manual_seed(seed)
    x = expert.sample(scan, state, n=n)[0].float()  # (n, 3)
    left = lateral_intent(x) > 0
    clusters = tuple(
        Cluster(
            name,
            float(mask.float().mean()),
            tuple(float(v) for v in (x[mask].mean(0) if mask.any() else torch.zeros(3))),
        )
        for name, mask in (("left", left), ("right", ~left))
    )
    reg = None
    if regression is not None:
        reg = tuple(float(v) for v in regression.sample(scan, state, n=1)[0, 0])
    data = kept_set_modes(scene)
    return ModesReport(
        rule="left if vy/1.5 + vyaw/1.57 > 0 else right",
        samples=n,
        clusters=clusters,
        dip_ratio=dip_ratio(lateral_intent(x)),
        regression=reg,
        data=data,
    )


def kept_set_modes(scene: DecisionPoint = DecisionPoint()) -> dict[str, float]:
    """DWA's kept set at `scene` split as `decision_point_modes` splits an expert's samples:
    its size `kept`, the share `left` with lateral_intent > 0 and its `dip_ratio` (inf when
    nothing is kept)."""
    kept = lateral_intent(dwa_kept_commands(scene))
    return {"kept": float(kept.numel()), "left": float((kept > 0).float().mean()) if kept.numel() else 0.0,
            "dip_ratio": dip_ratio(kept) if kept.numel() else float("inf")}


def two_modes(left: float, dip: float) -> bool:
    """Both sides hold >= 25 % and the density dips between them (dip ratio < 0.5): the
    rule of `ModesReport.bimodal`, for a kept set as for an expert's samples."""
    return 0.25 <= left <= 0.75 and dip < 0.5


def dip_ratio(intent: Tensor, width: float = 0.2) -> float:
    """Central bin count / min(max bin count left, max bin count right), intent (n,)."""
    k = torch.round(intent / width).long()
    centre = float((k == 0).sum())
    counts_left = torch.bincount(k[k > 0]) if bool((k > 0).any()) else torch.zeros(1)
    counts_right = torch.bincount(-k[k < 0]) if bool((k < 0).any()) else torch.zeros(1)
    peak = float(min(counts_left.max(), counts_right.max()))
    return centre / peak if peak > 0 else float("inf")
