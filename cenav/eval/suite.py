"""Benchmark suites: fixed obstacle forests and start–goal pairs (paper §4 "Simulation Environment").

The paper evaluates in four l = 20 m forests with N_o ∈ {100, 300, 500, 700} and 100 fixed
start–goal pairs per level. A suite here is generated deterministically from its spec
(numpy PCG64 seeded by (suite seed, version, level), float32 geometry) and identified by a
sha256 checksum over its boxes and pairs; generated suites are cached as JSON in
`cenav/eval/suites/` and loaded from there.

Decisions (docs/DESIGN.md §3):
- Pairs are robot-independent, so results of all robots compare: a pair is kept when a
  collision-free path exists for the 0.2 m circular agent (Table tab:dwa_params), and ℓ_i
  is that agent's shortest path. Start and goal keep `endpoint_clearance` = 0.6 m (the
  largest built-in robot, Spot) from every box, so every built-in robot can stand there.
- Start and goal are at least 10 m apart (docs/DESIGN.md §3); the start yaw faces the goal.
"""

from __future__ import annotations

import functools
import hashlib
import json
import logging
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
import torch

from cenav.errors import ConfigError
from cenav.world.forest import V1_FOREST, ForestParams, forest_boxes, forest_side
from cenav.world.world import World

__all__ = ["SUITES", "SUITE_DIR", "Suite", "SuiteSpec", "generate_level_pairs", "generate_suite", "get_suite", "radius_warning", "robot_radius_warning"]

log = logging.getLogger(__name__)

SUITE_DIR = Path(__file__).parent / "suites"


@dataclass(frozen=True)
class SuiteSpec:
    """How a suite is generated.

    Attributes:
        name: suite name ("paper", "quick", "smoke").
        version: bump when anything below changes; part of the seed and the checksum.
        size: side of the square [m] (paper §4: l = 20 m, read as the half-extent:
            `forest_side(20)` = 40 m; v1: 20 m).
        levels: N_o of each level (paper §4: 100, 300, 500, 700).
        pairs_per_level: fixed start–goal pairs per level (paper §4: 100).
        seed: base seed of the suite.
        agent_radius: radius of ℓ_i [m] (Table tab:dwa_params robot_radius: the paper's
            DWA table defines the agent).
        pair_radius: a pair is kept only when a path exists for a disc of this radius [m]
            (v2: 0.35 = every built-in robot's radius + 0.05 m; v1: the agent's 0.2 m).
        forest: obstacle shape of the levels (docs/DESIGN.md §3 "World").
        endpoint_clearance: clearance of start and goal from every box [m] (largest
            built-in robot radius, Spot 0.60 m).
        min_distance: smallest straight-line start–goal distance [m] (docs/DESIGN.md §3: 10).
        margin: start and goal lie in [margin, l - margin]^2 [m].
    """

    name: str
    version: int = 1
    size: float = 20.0  # [m] paper §4
    levels: tuple[int, ...] = (100, 300, 500, 700)  # paper §4
    pairs_per_level: int = 100  # paper §4
    seed: int = 2025
    agent_radius: float = 0.2  # [m] Table tab:dwa_params
    pair_radius: float = 0.35  # [m] widest built-in robot (spot, 0.30) + 0.05
    forest: ForestParams = field(default_factory=ForestParams)
    endpoint_clearance: float = 0.4  # [m] >= every built-in radius but Spot (0.60; see module doc)
    min_distance: float = 10.0  # [m] docs/DESIGN.md §3
    margin: float = 0.7  # [m]


# v2 (docs/DESIGN.md §3 "World"): l = 20 m read as the half-extent (a 40 m square), NavRL's
# obstacle widths, pairs passable for a 0.35 m disc. v1 stays loadable as "paper-v1".
_V1 = {"version": 1, "pair_radius": 0.2, "forest": V1_FOREST}
SUITES: dict[str, SuiteSpec] = {
    "paper": SuiteSpec("paper", version=2, size=forest_side(20.0)),
    "paper-v1": SuiteSpec("paper", **_V1),
    "quick": SuiteSpec("quick", version=2, size=forest_side(20.0), pairs_per_level=10, seed=3031),
    "quick-v1": SuiteSpec("quick", pairs_per_level=10, seed=3031, **_V1),
    "smoke": SuiteSpec("smoke", levels=(100,), pairs_per_level=4, seed=4047, **_V1),
}


@dataclass(frozen=True)
class Suite:
    """A fixed benchmark: L worlds and N = L · pairs_per_level start–goal pairs.

    Attributes:
        name, version, size: from the spec.
        levels: (L,) N_o of each level; world l of `world` is level l.
        boxes: (L, B, 5) float32 boxes (cx, cy, hx, hy, yaw), walls included.
        start: (N, 2) float32 start positions [m].
        goal: (N, 2) float32 goals [m].
        yaw: (N,) float32 start headings [rad] (facing the goal).
        level: (N,) int64 level (= world index) of each pair.
        shortest: (N,) float64 ℓ_i, shortest path of the 0.2 m agent [m].
        agent_radius: radius ℓ_i was computed for [m].
        pair_radius: every pair is passable for a disc of this radius [m].
        checksum: sha256 hex over name, version, size, levels, boxes and pairs.
    """

    name: str
    version: int
    size: float
    levels: tuple[int, ...]
    boxes: np.ndarray
    start: np.ndarray
    goal: np.ndarray
    yaw: np.ndarray
    level: np.ndarray
    shortest: np.ndarray
    agent_radius: float
    checksum: str
    pair_radius: float = 0.2
    _world: list[World] = field(default_factory=list, repr=False, compare=False)

    @property
    def num_pairs(self) -> int:
        """N."""
        return int(self.start.shape[0])

    def first_pairs(self, pairs_per_level: int) -> Suite:
        """The suite cut to the first `pairs_per_level` pairs of each level (all of a level
        with fewer), in suite order; same worlds and name, checksum over what is kept."""
        if pairs_per_level < 1:
            raise ConfigError(f"pairs per level must be >= 1, got {pairs_per_level}")
        keep = np.zeros(self.num_pairs, dtype=bool)
        for lv in range(len(self.levels)):  # a handful of levels
            keep[np.flatnonzero(self.level == lv)[:pairs_per_level]] = True
        arrays = {k: getattr(self, k)[keep] for k in ("start", "goal", "yaw", "level")}
        digest = suite_checksum(self.name, self.version, self.size, self.levels, self.boxes, **arrays)
        return replace(self, shortest=self.shortest[keep], checksum=digest, **arrays)

    def world(self, device: torch.device | str = "cpu") -> World:
        """The L level worlds as one World (built once, then moved to `device`)."""
        if not self._world:
            self._world.append(level_world(self.boxes, self.size))
        w = self._world[0]
        return w if torch.device(device) == w.device else w.to(device)

    def to_json(self) -> dict[str, object]:
        """JSON-serialisable dict (float32 values written as exact decimal doubles)."""
        return {
            "name": self.name,
            "version": self.version,
            "size": self.size,
            "levels": list(self.levels),
            "agent_radius": self.agent_radius,
            "pair_radius": self.pair_radius,
            "checksum": self.checksum,
            "boxes": self.boxes.astype(np.float64).tolist(),
            "start": self.start.astype(np.float64).tolist(),
            "goal": self.goal.astype(np.float64).tolist(),
            "yaw": self.yaw.astype(np.float64).tolist(),
            "level": self.level.tolist(),
            "shortest": self.shortest.tolist(),
        }

    @staticmethod
    def from_json(data: dict[str, object]) -> Suite:
        """Inverse of `to_json`; raises ConfigError when the stored checksum does not match."""
        try:
            arrays = {
                "boxes": np.asarray(data["boxes"], dtype=np.float32),
                "start": np.asarray(data["start"], dtype=np.float32),
                "goal": np.asarray(data["goal"], dtype=np.float32),
                "yaw": np.asarray(data["yaw"], dtype=np.float32),
                "level": np.asarray(data["level"], dtype=np.int64),
            }
            name, version = str(data["name"]), int(data["version"])  # type: ignore[call-overload]
            size = float(data["size"])  # type: ignore[arg-type]
            levels = tuple(int(n) for n in data["levels"])  # type: ignore[attr-defined]
            shortest = np.asarray(data["shortest"], dtype=np.float64)
            agent_radius = float(data["agent_radius"])  # type: ignore[arg-type]
            pair_radius = float(data.get("pair_radius", agent_radius))  # type: ignore[arg-type]
            stored = str(data["checksum"])
        except KeyError as exc:
            raise ConfigError(f"invalid suite file: no field {exc} (the built-in suites' files in "
                              "cenav/eval/suites/ show the format)") from exc
        except (TypeError, ValueError, AttributeError) as exc:
            raise ConfigError(f"invalid suite file: {exc}") from exc
        digest = suite_checksum(name, version, size, levels, **arrays)
        if digest != stored:
            raise ConfigError(f"suite '{name}' v{version}: checksum mismatch ({digest} != {stored})")
        return Suite(name, version, size, levels, shortest=shortest, agent_radius=agent_radius,
                     checksum=digest, pair_radius=pair_radius, **arrays)


def suite_checksum(
    name: str,
    version: int,
    size: float,
    levels: tuple[int, ...],
    boxes: np.ndarray,
    start: np.ndarray,
    goal: np.ndarray,
    yaw: np.ndarray,
    level: np.ndarray,
) -> str:
    """sha256 over a header and the exact little-endian bytes of the float32 boxes and pairs."""
    h = hashlib.sha256()
    h.update(f"cenav-suite|{name}|{version}|{size!r}|{list(levels)}".encode())
    for arr, dtype in ((boxes, "<f4"), (start, "<f4"), (goal, "<f4"), (yaw, "<f4"), (level, "<i8")):
        h.update(np.ascontiguousarray(arr, dtype=dtype).tobytes())
    return h.hexdigest()


def passable_labels(world: World, w: int, radius: float) -> np.ndarray:
    """(H, W) int labels of the free regions of world `w` for a disc of `radius` [m] at the
    path grid (4-connected, the connectivity of the path search: its diagonal moves need
    both side cells free); 0 marks occupied cells."""
    from scipy import ndimage

    from cenav.world.occupancy import rasterise
    from cenav.world.paths import PATH_RESOLUTION

    labels, _ = ndimage.label(~rasterise(world, w, PATH_RESOLUTION, radius))
    return labels


def passable(
    world: World, w: int, start: np.ndarray, goal: np.ndarray, radius: float, labels: np.ndarray | None = None
) -> np.ndarray:
    """(N,) bool: a collision-free path joins start (N, 2) and goal (N, 2) [m] in world `w`
    for a disc of `radius` [m] (both endpoints free and in the same region). `labels`:
    `passable_labels(world, w, radius)` when already computed (one raster per world)."""
    from cenav.world.paths import PATH_RESOLUTION, snap_to_free

    labels = passable_labels(world, w, radius) if labels is None else labels
    free, flat = labels > 0, labels.reshape(-1)
    sc = snap_to_free(np.asarray(start, np.float64), free, PATH_RESOLUTION)
    gc = snap_to_free(np.asarray(goal, np.float64), free, PATH_RESOLUTION)
    ls, lg = flat[np.maximum(sc, 0)], flat[np.maximum(gc, 0)]
    return (sc >= 0) & (gc >= 0) & (ls > 0) & (ls == lg)


def candidate_pairs(
    world: World, w: int, spec: SuiteSpec, rng: np.random.Generator, batch: int = 1024
) -> np.ndarray:
    """(M, 2, 2) float32 (start | goal, xy) pairs of world `w` from `batch` uniform draws in
    [margin, size - margin]^2: |goal - start| >= min_distance and both endpoints clear of
    every box by endpoint_clearance (no passability test yet)."""
    lo, hi = spec.margin, spec.size - spec.margin
    pts = rng.uniform(lo, hi, size=(batch, 2, 2)).astype(np.float32)
    pts = pts[np.linalg.norm(pts[:, 1] - pts[:, 0], axis=1) >= spec.min_distance]
    flat = torch.from_numpy(pts.reshape(-1, 2))
    idx = torch.full((flat.shape[0],), w, dtype=torch.long)
    clear = ~world.collides(flat, spec.endpoint_clearance, idx).numpy().reshape(-1, 2)
    return pts[clear.all(1)]


def suite_worlds(spec: SuiteSpec) -> World:
    """The L level forests of a spec as one World (levels padded with copies of a wall)."""
    per_level = [
        forest_boxes(spec.size, n_o, np.random.default_rng([spec.seed, spec.version, i, 0]), spec.forest)
        for i, n_o in enumerate(spec.levels)  # a few levels
    ]
    B = max(b.shape[0] for b in per_level)
    # Pad with copies of the level's last wall (the suite's stored boxes and checksum keep
    # this layout); `level_world` marks the copies invalid.
    boxes = np.stack([np.concatenate([b, np.repeat(b[-1:], B - b.shape[0], 0)]) for b in per_level])
    return level_world(boxes.astype(np.float32), spec.size)


def level_world(boxes: np.ndarray, size: float) -> World:
    """The (L, B, 5) level boxes of a suite, squares of side `size` [m], as one World.

    Levels are padded to B rows with copies of a wall; every repeat of a row is marked invalid,
    which changes no query (a copy has the same geometry) but keeps the copies out of the
    spatial index's K-nearest lists: there, hundreds of copies of one wall filled every list
    near it, so no certificate held and those queries fell through to the all-boxes pass
    (docs/DESIGN.md §3, "Suite worlds without duplicate boxes")."""
    valid = np.zeros(boxes.shape[:2], dtype=bool)
    for lv in range(boxes.shape[0]):  # a handful of levels
        valid[lv, np.unique(boxes[lv], axis=0, return_index=True)[1]] = True
    b = torch.from_numpy(np.ascontiguousarray(boxes, dtype=np.float32))
    return World(b, torch.from_numpy(valid), torch.full((b.shape[0], 2), float(size)))


def _level_pairs(
    world: World, w: int, spec: SuiteSpec, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Rejection-sample `pairs_per_level` pairs in world `w`, kept in draw order: endpoints
    clear of boxes by `endpoint_clearance`, |goal - start| >= min_distance, passable for a
    disc of `pair_radius` (`passable`), then ℓ_i (at `agent_radius`) finite."""
    from cenav.world.paths import shortest_path_lengths

    n, batch = spec.pairs_per_level, 1024
    labels = passable_labels(world, w, spec.pair_radius)  # one raster per level
    pool: list[np.ndarray] = []
    have = 0
    starts, goals, lengths = [], [], []
    for _attempt in range(400):  # batches of candidates until enough pairs are found
        pts = candidate_pairs(world, w, spec, rng, batch)
        if pts.shape[0] == 0:
            continue
        same = passable(world, w, pts[:, 0], pts[:, 1], spec.pair_radius, labels)
        pool.append(pts[same])
        have += int(same.sum())
        if have < n - sum(x.shape[0] for x in starts):
            continue
        # ℓ_i of just the pairs still needed (in draw order); the rest stay pooled
        cand = np.concatenate(pool)
        need = n - sum(x.shape[0] for x in starts)
        cand, rest = cand[:need], cand[need:]
        pool, have = [rest], rest.shape[0]
        ell = np.asarray(shortest_path_lengths(world, w, cand[:, 0], cand[:, 1], spec.agent_radius))
        ok = np.isfinite(ell)
        starts.append(cand[ok, 0])
        goals.append(cand[ok, 1])
        lengths.append(ell[ok].astype(np.float64))
        if sum(x.shape[0] for x in starts) >= n:
            return (np.concatenate(starts)[:n], np.concatenate(goals)[:n], np.concatenate(lengths)[:n])
    raise ConfigError(f"suite '{spec.name}': level {w} has too few feasible start-goal pairs")


def generate_level_pairs(spec: SuiteSpec, world: World, w: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Level `w`'s pairs as `generate_suite` draws them: its generator is seeded by (suite
    seed, version, level) alone, so a level regenerates without the others.

    Args:
        world: `suite_worlds(spec)`.
    Returns:
        starts (P, 2), goals (P, 2) [m] float32, ℓ_i (P,) [m] float64; P = pairs_per_level.
    """
    rng = np.random.default_rng([spec.seed, spec.version, w, 1])
    return _level_pairs(world, w, spec, rng)


def generate_suite(spec: SuiteSpec) -> Suite:
    """Generate a suite from its spec (deterministic; see module docstring)."""
    world = suite_worlds(spec)
    boxes = world.boxes.numpy()
    s, g, ell, lv = [], [], [], []
    for i in range(len(spec.levels)):
        si, gi, li = generate_level_pairs(spec, world, i)
        s.append(si)
        g.append(gi)
        ell.append(li)
        lv.append(np.full(si.shape[0], i, dtype=np.int64))
    start, goal = np.concatenate(s), np.concatenate(g)
    d = goal.astype(np.float64) - start.astype(np.float64)
    yaw = np.arctan2(d[:, 1], d[:, 0]).astype(np.float32)
    level = np.concatenate(lv)
    digest = suite_checksum(spec.name, spec.version, spec.size, spec.levels, boxes, start, goal, yaw, level)
    return Suite(spec.name, spec.version, spec.size, tuple(spec.levels), boxes, start, goal, yaw,
                 level, np.concatenate(ell), spec.agent_radius, digest, spec.pair_radius, [world])


def suite_path(name: str, version: int) -> Path:
    """Cache file of a built-in suite: cenav/eval/suites/<name>_v<version>.json."""
    return SUITE_DIR / f"{name}_v{version}.json"


def save_suite(suite: Suite, path: Path) -> None:
    """Write `suite.to_json()` to `path`."""
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(suite.to_json(), separators=(",", ":")))


def radius_warning(suite: str | Suite, radius: float) -> str | None:
    """The warning for a robot of `radius` [m] wider than the disc the suite's pairs were
    selected for (`pair_radius`): some of its pairs may be impassable for that robot, so a
    low SR there says little. `suite`: a loaded Suite, or a built-in suite's name (read from
    its spec, nothing loaded). None when the robot fits, or for a name that is no built-in
    suite (a suite file: `cenav-cli suite check --suite FILE` loads it)."""
    if isinstance(suite, str):
        spec = SUITES.get(suite)
        if spec is None:
            return None
        name, pair_radius = suite, spec.pair_radius
    else:
        name, pair_radius = suite.name, suite.pair_radius
    if radius <= pair_radius:
        return None
    return (f"robot radius {radius:.2f} m is wider than the {pair_radius:.2f} m disc the {name} suite's pairs "
            "were selected for: some pairs may be impassable for it (`cenav-cli suite check --robot ...` "
            "prints the passable fraction per level)")


def robot_radius_warning(suite: str | Suite, robot: object) -> str | None:
    """`radius_warning` for `robot` (a name, profile file or profile; None for "ideal")."""
    from cenav.embodiments.profiles import resolve_profile

    profile = resolve_profile(robot)  # type: ignore[arg-type]
    return None if profile is None else radius_warning(suite, profile.radius)


@functools.cache
def get_suite(name: str) -> Suite:
    """A built-in suite by name ("paper", "quick", "smoke") or a suite JSON file path.

    Built-in suites load from the cache in cenav/eval/suites/ when present (generated and
    cached otherwise). Raises ConfigError for an unknown name or an invalid file.
    """
    if name not in SUITES:
        p = Path(name)
        if p.suffix == ".json" and p.is_file():
            try:
                data = json.loads(p.read_text(encoding="utf-8"))
            except (OSError, UnicodeDecodeError, ValueError) as exc:
                raise ConfigError(f"suite file {p}: not readable JSON ({exc})") from exc
            if not isinstance(data, dict):
                raise ConfigError(f"suite file {p}: invalid suite file: not a JSON object")
            try:
                return Suite.from_json(data)
            except ConfigError as exc:
                raise ConfigError(f"suite file {p}: {exc}") from exc
        raise ConfigError(f"unknown suite '{name}' (built-in: {', '.join(SUITES)}; or a .json file)")
    spec = SUITES[name]
    path = suite_path(spec.name, spec.version)
    if path.is_file():
        return Suite.from_json(json.loads(path.read_text()))
    log.info("generating suite %s v%d", name, spec.version)
    suite = generate_suite(spec)
    try:
        save_suite(suite, path)
    except OSError as exc:  # read-only install: keep the generated suite in memory
        log.warning("could not cache suite %s: %s", name, exc)
    return suite
