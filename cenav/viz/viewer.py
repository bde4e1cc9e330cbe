"""The viser 3-D viewer: worlds, evaluation rollouts and the decision point (paper Fig. 4).

`start_viewer(host, port, ...)` starts viser's own web server (its own thread and port, so the
API is never blocked) and returns a `Viewer` handle with `.stop()`. Data go to the browser
once (all trajectories as one line-segment node, all obstacles as one batched mesh); playback
only updates the robots' batched transforms and the selected robot's rays per frame.
"""

from __future__ import annotations

import logging
import math
import threading
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch
import viser

from cenav.embodiments.plant import VelocityLimits
from cenav.errors import ConfigError
from cenav.models.expert import action_scale
from cenav.sim.observation import NUM_RAYS, SCAN_RANGE
from cenav.viz.decision_point import (
    VELOCITY_SCALE,
    DecisionPoint,
    DecisionPointParams,
    Sampler,
    body_state,
    decision_point,
    decision_point_world,
    format_centres,
    frame_camera,
    panel_bounds,
    two_means,
    velocity_panel_origins,
)
from cenav.viz.rollouts import RolloutSet, find_runs, load_rollouts
from cenav.viz.run_report import run_robot_name
from cenav.viz.scene import (
    SceneStyle,
    add_world,
    outcome_colors,
    ray_segments,
    robot_instances,
    trajectory_segments,
    unit_box_mesh,
    view_bounds,
)
from cenav.world.world import World

__all__ = ["Viewer", "ViewerConfig", "start_viewer"]

_log = logging.getLogger("cenav.viz")

CLUSTER_COLORS = np.array([[37, 99, 235], [219, 39, 119]], dtype=np.uint8)  # left blue, right magenta
RAY_COLOR = (250, 204, 21)
WORLD_MARGIN = 0.5  # [m] around the world (and every path in it) when a run or world is shown
EPISODE_MARGIN = 1.0  # [m] around the selected episode's path and goal when it is picked
NO_LEVEL = "(none)"  # the level / world list when no run is loaded


@dataclass(frozen=True)
class ViewerConfig:
    """What the viewer can show.

    Attributes:
        runs_root: folder searched (recursively) for run folders with `trajectories.npz`.
        experts: expert name -> checkpoint path or an object with `.sample(scan, state, n)`.
        refiner: deployed refiner `act(scan, state) -> (E, 3)` for v_final, or None.
        robot_limits: the refiner's robot command range, drawn as a box in the v_final panel
            (flat on an axis the robot lacks), or None.
        robot_radius: drawn robot radius [m] (paper DWA radius 0.2 m, Table tab:dwa_params).
        fps: playback frame rate [1/s].
        decision: decision-point scene parameters.
        style: drawing style.
    """

    runs_root: Path | None = None
    experts: Mapping[str, Any] = field(default_factory=dict)
    refiner: Callable[[torch.Tensor, torch.Tensor], torch.Tensor] | None = None
    robot_limits: VelocityLimits | None = None
    robot_radius: float = 0.2  # [m] Table tab:dwa_params
    fps: float = 20.0  # [1/s]
    decision: DecisionPointParams = field(default_factory=DecisionPointParams)
    style: SceneStyle = field(default_factory=SceneStyle)


def _ground_hit(origin: tuple[float, float, float], direction: tuple[float, float, float]) -> np.ndarray | None:
    """Intersection (x, y) of a click ray with the floor z = 0: p = o + t d, t = -o_z / d_z."""
    o, d = np.asarray(origin, np.float64), np.asarray(direction, np.float64)
    if abs(d[2]) < 1e-9:
        return None
    t = -o[2] / d[2]
    return None if t < 0 else (o + t * d)[:2]


class Viewer:
    """Handle of a running viewer: the viser server plus the scene state it shows."""

    def __init__(self, server: viser.ViserServer, config: ViewerConfig) -> None:
        self.server = server
        self.config = config
        self._lock = threading.RLock()
        self._stop = threading.Event()
        self._playing = threading.Event()
        self._rollouts: RolloutSet | None = None
        self._episodes = np.zeros(0, np.int64)  # episodes of the shown world
        self._world_index = 0
        self._robots: viser.BatchedMeshHandle | None = None
        self._rays: viser.LineSegmentsHandle | None = None
        self._experts: dict[str, Any] = {}
        self._decision: DecisionPoint | None = None
        self.decision_camera: tuple[np.ndarray, np.ndarray] | None = None  # (position, look_at) [m]
        self.camera: tuple[np.ndarray, np.ndarray] | None = None  # last framing of any view, (position, look_at) [m]
        self._run_robot: tuple[RolloutSet | None, str] = (None, "")  # the picked run's rollouts and robot name
        self._place: list[np.ndarray] = []
        self._build_gui()
        self._thread = threading.Thread(target=self._play_loop, name="cenav-viewer-play", daemon=True)
        self._thread.start()

    # ------------------------------------------------------------------ public API
    @property
    def url(self) -> str:
        host = self.server.get_host()
        return f"http://{'127.0.0.1' if host in ('0.0.0.0', '') else host}:{self.server.get_port()}"

    @property
    def port(self) -> int:
        return self.server.get_port()

    def node_names(self) -> list[str]:
        """Names of the scene nodes currently in the scene (server side)."""
        return sorted(self.server.scene._handle_from_node_name.keys())

    def stop(self) -> None:
        """Stop playback and the viser server."""
        self._stop.set()
        self._playing.clear()
        self._thread.join(timeout=2.0)
        self.server.stop()

    def open_run(self, run: str) -> str | None:
        """Load the rollouts of `run` (a run folder name, or a job id) as if picked in the GUI.

        A job id selects the newest run folder below that job's folder (`<runs_root>/<id>/...`).
        Returns the run folder name shown, or None when `run` has no rollouts (yet).
        """
        runs = find_runs(self.config.runs_root)
        if run in runs:
            name = run
        else:
            name = next((n for n in runs if Path(n).parts and Path(n).parts[0] == run), None)
            if name is None:
                return None
        with self._lock:
            self._run.options = ["(none)", *runs]
            if self._run.value == name:
                self._on_run()  # reload: the value did not change, so no callback fires
            else:
                self._run.value = name  # fires _on_run
        return name

    def show_rollouts(self, rollouts: RolloutSet, world_index: int | None = None) -> None:
        """Show one world of `rollouts` with all its episodes (paths coloured by outcome)."""
        with self._lock:
            self._rollouts = rollouts
            w = int(rollouts.world_idx[0]) if world_index is None else int(world_index)
            self._world_index = w
            self._episodes = np.flatnonzero(rollouts.world_idx == w)
            self._clear("/rollout", "/decision", "/world", "/place")
            add_world(self.server.scene, rollouts.world, w, style=self.config.style)
            ep = self._episodes
            seg, owner = trajectory_segments(
                rollouts.poses[ep], rollouts.lengths[ep], z=self.config.style.trajectory_z
            )
            colors = outcome_colors(rollouts.outcomes[ep])[owner]
            if len(seg):
                self.server.scene.add_line_segments(
                    "/rollout/paths", seg, np.repeat(colors[:, None], 2, axis=1),
                    thickness=self.config.style.trajectory_thickness,
                )
            goals = np.concatenate([rollouts.goals[ep], np.full((len(ep), 1), 0.05, np.float32)], axis=1)
            self.server.scene.add_point_cloud(
                "/rollout/goals", goals, outcome_colors(rollouts.outcomes[ep]),
                point_size=self.config.style.goal_size, point_shape="diamond",
            )
            pos, wxyz, scales = robot_instances(rollouts.pose_at(0, ep), self.config.robot_radius, self.config.style.robot_height)
            v, f = unit_box_mesh()
            self._robots = self.server.scene.add_batched_meshes_simple(
                "/rollout/robots", v, f, batched_wxyzs=wxyz, batched_positions=pos,
                batched_scales=scales, batched_colors=outcome_colors(rollouts.outcomes[ep]), lod="off",
            )
            self._rays = None
            self._step.max = max(rollouts.num_steps - 1, 1)
            self._step.value = 0
            self._episode.max = max(len(ep) - 1, 1)
            self._episode.value = 0
            counts = np.bincount(rollouts.outcomes[ep].astype(np.int64), minlength=4)
            run, robot = self._run_robot
            self._info.content = (
                (f"robot **{robot}** — " if robot and run is rollouts else "")  # every level of the run
                + f"**{len(ep)} episodes** in world {w}: {counts[1]} success, "
                f"{counts[2]} collision, {counts[3]} timeout"
            )
            self._render_step(0)
            self._frame_world()

    def show_decision_point(self, expert: str | Any | None = None) -> DecisionPoint:
        """Run and show the decision-point experiment (Fig. 4) with an expert (a name of
        `config.experts` or an object with `.sample`); the first expert when None."""
        sampler = self._sampler(expert)
        dp = decision_point(sampler, self.config.refiner, self.config.decision)
        with self._lock:
            self._playing.clear()
            self._decision = dp
            self._rollouts = None
            world = decision_point_world(self.config.decision)
            self._clear("/rollout", "/decision", "/world", "/place")
            add_world(self.server.scene, world, 0, style=self.config.style)
            n, t = dp.poses.shape[:2]
            seg, owner = trajectory_segments(dp.poses, np.full(n, t), z=self.config.style.trajectory_z)
            side_colors = CLUSTER_COLORS[(dp.side < 0).astype(np.int64)][owner]
            self.server.scene.add_line_segments(
                "/decision/paths", seg, np.repeat(side_colors[:, None], 2, axis=1),
                thickness=self.config.style.trajectory_thickness,
            )
            limits = self._panel_limits(dp)
            if self.config.robot_limits is not None:  # the panels hold the robot's range too
                limits = np.maximum(limits, self.config.robot_limits.as_tensor().numpy())
            origin_ref, origin_final = velocity_panel_origins(
                (float(world.extent[0, 0]), float(world.extent[0, 1])), limits)
            self._add_velocity_cloud("/decision/v_ref", dp.v_ref, dp.v_ref_labels, origin_ref, "v_ref (expert)", limits)
            if dp.v_final is not None and dp.v_final_labels is not None:
                self._add_velocity_cloud("/decision/v_final", dp.v_final, dp.v_final_labels, origin_final,
                                         "v_final (refiner)", limits)
                if self.config.robot_limits is not None:
                    self._add_range_box("/decision/v_final/range", self.config.robot_limits, origin_final)
            self._frame_decision_point(world, [origin_ref, origin_final], limits)
            left = float((dp.side > 0).mean())
            self._dp_text.content = (
                f"**{n} robots**: {left:.0%} pass left, {1 - left:.0%} right.  \n"
                f"v_ref cluster weights: left **{dp.weights[0]:.2f}**, right **{dp.weights[1]:.2f}**  \n"
                f"separation (Ashman D): **{dp.separation:.1f}** (> 2: two modes)  \n"
                f"centres (vx, vy, vyaw): {format_centres(dp.centres)}"
            )
        return dp

    # ------------------------------------------------------------------ GUI
    def _build_gui(self) -> None:
        gui = self.server.gui
        tabs = gui.add_tab_group()
        with tabs.add_tab("Rollouts"):
            runs = self._run_options()
            self._run = gui.add_dropdown("run", ["(none)", *runs], initial_value="(none)")
            self._refresh = gui.add_button("refresh runs")
            self._level = gui.add_dropdown("level / world", ["0"], initial_value="0")
            self._episode = gui.add_slider("episode", 0, 1, 1, 0)
            self._step = gui.add_slider("step", 0, 1, 1, 0)
            self._play = gui.add_button("play / pause")
            self._speed = gui.add_slider("speed [steps/frame]", 1, 10, 1, 1)
            self._info = gui.add_markdown("no run loaded")
        with tabs.add_tab("Decision point"):
            names = list(self._expert_sources()) or ["(no expert)"]
            self._expert = gui.add_dropdown("expert", names, initial_value=names[0])
            self._dp_run = gui.add_button("run decision point")
            self._place_mode = gui.add_checkbox("place robot (click point, then heading)", False)
            self._dp_text = gui.add_markdown("pick an expert and run")

        self._run.on_update(lambda _: self._on_run())
        self._refresh.on_click(lambda _: self._on_refresh())
        self._level.on_update(lambda _: self._on_level())
        self._episode.on_update(lambda _: self._on_episode())
        self._step.on_update(lambda _: self._render_step(int(self._step.value)))
        self._play.on_click(lambda _: self._toggle_play())
        self._dp_run.on_click(lambda _: self._safe(lambda: self.show_decision_point(self._expert.value)))
        self._place_mode.on_update(lambda _: self._place.clear())
        self.server.scene.on_click()(self._on_scene_click)

    def _safe(self, fn: Callable[[], Any]) -> None:
        try:
            fn()
        except Exception as err:  # a GUI action must not kill the server thread
            _log.exception("viewer action failed")
            self._dp_text.content = f"error: {err}"

    def _run_options(self) -> list[str]:
        return list(find_runs(self.config.runs_root))

    def _expert_sources(self) -> dict[str, Any]:
        """The shipped General Experts but regression (velflow first: the paper's expert, the
        dropdown's default), the `expert.pt` checkpoints found below `runs_root`, and the
        configured experts."""
        from cenav.models.shipped import shipped_experts

        # ge-velflow first (the paper's expert, the default), then the others in manifest order
        shipped = sorted((e for e in shipped_experts() if e.kind != "regression"), key=lambda e: e.name != "ge-velflow")
        found: dict[str, Any] = {e.name: e.path for e in shipped}
        root = self.config.runs_root
        if root is not None and Path(root).is_dir():
            for p in sorted(Path(root).rglob("expert.pt")):
                found[str(p.parent.relative_to(root))] = p
        return {**found, **self.config.experts}

    def _on_refresh(self) -> None:
        self._run.options = ["(none)", *self._run_options()]
        self._expert.options = list(self._expert_sources()) or ["(no expert)"]

    def _on_run(self) -> None:
        name = self._run.value
        runs = find_runs(self.config.runs_root)
        if name not in runs:
            return
        try:
            rs = load_rollouts(runs[name])
            robot = run_robot_name(runs[name])
        except Exception as err:  # any failed load: the panel shows why, beside an empty scene
            if not isinstance(err, ConfigError):
                _log.exception("loading run %s failed", name)
            self._clear_rollouts()
            self._info.content = f"error: {err}"
            return
        worlds = sorted({int(w) for w in rs.world_idx})
        levels = {int(w): int(lv) for w, lv in zip(rs.world_idx, rs.levels, strict=True)}
        self._level.options = [f"{w}" if not levels.get(w) else f"{w} (N_o={levels[w]})" for w in worlds]
        self._run_robot = (rs, robot)
        self.show_rollouts(rs, worlds[0])

    def _clear_rollouts(self) -> None:
        """Empty scene and level list: nothing of a previous run stays beside a load error."""
        with self._lock:
            self._playing.clear()
            self._rollouts = None
            self._episodes = np.zeros(0, np.int64)
            self._clear("/rollout", "/decision", "/world", "/place")
            self._level.options = [NO_LEVEL]
            self._run_robot = (None, "")
            self._step.value = 0
            self._step.max = 1
            self._episode.value = 0
            self._episode.max = 1

    def _on_level(self) -> None:
        if self._rollouts is None or self._level.value == NO_LEVEL:
            return
        w = int(str(self._level.value).split()[0])
        if w != self._world_index and w in set(self._rollouts.world_idx.tolist()):
            self.show_rollouts(self._rollouts, w)

    def _on_episode(self) -> None:
        """A picked episode: draw its robot's rays and frame its path."""
        self._render_step(int(self._step.value))
        self._frame_episode()

    def _frame_world(self) -> None:
        """Frame the shown world: its extent [0, e_x] x [0, e_y] and every shown path and goal,
        WORLD_MARGIN around them."""
        with self._lock:
            rs = self._rollouts
            if rs is None:
                return
            ex, ey = (float(v) for v in rs.world.extent[self._world_index])
            xy = np.concatenate([np.array([[0.0, 0.0], [ex, ey]], np.float32), rs.path_xy(self._episodes)])
            self._point_camera(*view_bounds(xy, WORLD_MARGIN, self.config.style.obstacle_height))

    def _frame_episode(self) -> None:
        """Frame the selected episode: its path and goal, EPISODE_MARGIN around them."""
        with self._lock:
            rs, ep = self._rollouts, self._episodes
            if rs is None or not len(ep):
                return
            sel = ep[int(np.clip(self._episode.value, 0, len(ep) - 1))]
            self._point_camera(*view_bounds(rs.path_xy(np.array([sel])), EPISODE_MARGIN,
                                            self.config.style.obstacle_height))

    def _point_camera(self, lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Point the initial camera and every open client's at the box [lo, hi] (3,) [m]
        (`frame_camera`); returns (position, look_at)."""
        position, look_at = frame_camera(lo, hi, self.server.initial_camera.fov)
        self.camera = (position, look_at)
        self.server.initial_camera.look_at = look_at
        self.server.initial_camera.position = position
        for client in self.server.get_clients().values():
            client.camera.look_at = look_at
            client.camera.position = position
        return position, look_at

    def _toggle_play(self) -> None:
        if self._playing.is_set():
            self._playing.clear()
        else:
            self._playing.set()

    def _play_loop(self) -> None:
        """Playback thread: advance the step slider at `fps` while playing."""
        while not self._stop.wait(1.0 / self.config.fps):
            if not self._playing.is_set() or self._rollouts is None:
                continue
            step = int(self._step.value) + int(self._speed.value)
            self._step.value = step if step <= self._step.max else 0
            self._render_step(int(self._step.value))

    def _render_step(self, step: int) -> None:
        """Move all robots to `step` (one batched update) and redraw the selected robot's rays."""
        with self._lock:
            rs = self._rollouts
            if rs is None or self._robots is None or not len(self._episodes):
                return
            ep = self._episodes
            pose = rs.pose_at(step, ep)
            pos, wxyz, _ = robot_instances(pose, self.config.robot_radius, self.config.style.robot_height)
            self._robots.batched_positions = pos
            self._robots.batched_wxyzs = wxyz
            sel = int(np.clip(self._episode.value, 0, len(ep) - 1))
            p = torch.as_tensor(pose[sel : sel + 1], dtype=torch.float32)
            scan = rs.world.scan(p[:, :2], p[:, 2], torch.tensor([self._world_index]), NUM_RAYS, SCAN_RANGE)
            seg = ray_segments(pose[sel], scan[0].numpy(), z=self.config.style.ray_z)
            if self._rays is None:
                self._rays = self.server.scene.add_line_segments(
                    "/rollout/rays", seg, RAY_COLOR, thickness=self.config.style.ray_thickness
                )
            else:
                self._rays.points = seg

    # ------------------------------------------------------------------ decision point
    def _sampler(self, expert: str | Any | None) -> Sampler:
        sources = self._expert_sources()
        if expert is None:
            if not sources:
                raise ConfigError("no expert configured for the decision point")
            expert = next(iter(sources))
        if isinstance(expert, str):
            if expert not in sources:
                raise ConfigError(f"unknown expert {expert!r} (known: {', '.join(sources) or 'none'})")
            if expert not in self._experts:
                spec = sources[expert]
                if isinstance(spec, str | Path):
                    from cenav.models.checkpoint import load_expert

                    spec = load_expert(Path(spec)).float()  # shipped files hold fp16 weights
                self._experts[expert] = spec
            model = self._experts[expert]
        else:
            model = expert
        def sample(scan: torch.Tensor, state: torch.Tensor, n: int) -> torch.Tensor:
            with torch.no_grad():  # drawing only: a trained expert's parameters require grad
                return model.sample(scan, state, n)

        return sample

    @staticmethod
    def _panel_limits(dp: DecisionPoint) -> np.ndarray:
        """(3,) half-range of the velocity panels: the experts' limits, or more when a
        command exceeds them (a panel must hold every point)."""
        points = [dp.v_ref] + ([dp.v_final] if dp.v_final is not None else [])
        reach = np.abs(np.concatenate(points)).max(0) if len(dp.v_ref) else np.zeros(3)
        return np.maximum(action_scale().numpy().astype(np.float64), reach)

    def _frame_decision_point(self, world: World, origins: list[np.ndarray], limits: np.ndarray) -> None:
        """Point the camera (the initial one and every open client's) at the world and both
        velocity panels."""
        ex, ey = (float(v) for v in world.extent[0])
        boxes = [(np.zeros(3), np.array([ex, ey, 1.0]))] + [panel_bounds(o, limits) for o in origins]
        lo = np.min([b[0] for b in boxes], axis=0)
        hi = np.max([b[1] for b in boxes], axis=0)
        self.decision_camera = self._point_camera(lo, hi)

    def _add_velocity_cloud(self, name: str, v: np.ndarray, labels: np.ndarray, origin: np.ndarray, title: str,
                            limits: np.ndarray | None = None) -> None:
        """Point cloud of commands in velocity space: position = origin + s (vx, vy, vyaw)
        [s = VELOCITY_SCALE m per m/s or rad/s]; the title floats above the panel."""
        scene = self.server.scene
        top = VELOCITY_SCALE * float((action_scale().numpy() if limits is None else limits)[2]) + 0.5
        scene.add_frame(f"{name}/axes", axes_length=VELOCITY_SCALE, axes_radius=0.02, position=tuple(origin))
        scene.add_label(f"{name}/title", title, position=tuple(origin + np.array([0.0, 0.0, top])))
        scene.add_point_cloud(
            f"{name}/points", VELOCITY_SCALE * np.asarray(v, np.float32), CLUSTER_COLORS[np.asarray(labels, np.int64)],
            point_size=0.08, point_shape="circle", position=tuple(origin),
        )

    def _add_range_box(self, name: str, limits: VelocityLimits, origin: np.ndarray) -> None:
        """Wireframe box of the command range [lower, upper] in a velocity panel: centre
        origin + s (lower + upper) / 2, size s (upper - lower) (s = VELOCITY_SCALE)."""
        lo, hi = (np.asarray(b, np.float64) for b in (limits.lower, limits.upper))
        size = np.maximum(VELOCITY_SCALE * (hi - lo), 0.01)  # an absent axis: a flat box
        self.server.scene.add_box(name, color=(16, 185, 129), dimensions=tuple(size), wireframe=True,
                                  position=tuple(np.asarray(origin) + VELOCITY_SCALE * 0.5 * (lo + hi)))

    def _on_scene_click(self, event: viser.SceneClickEvent) -> None:
        """Place-robot mode: first click = position, second = heading; then show v_ref there."""
        if not self._place_mode.value:
            return
        hit = _ground_hit(event.ray_origin, event.ray_direction)
        if hit is None:
            return
        self._place.append(hit)
        if len(self._place) == 1:
            self.server.scene.add_icosphere("/place/robot", radius=0.15, color=(250, 204, 21), position=(hit[0], hit[1], 0.15))
            return
        start, toward = self._place[0], self._place[1]
        self._place.clear()
        yaw = math.atan2(toward[1] - start[1], toward[0] - start[0])
        self._safe(lambda: self.show_v_ref_at(start, yaw))

    def show_v_ref_at(self, xy: np.ndarray, yaw: float, samples: int = 400) -> np.ndarray:
        """v_ref distribution (samples, 3) of the current expert for a robot at (x, y, yaw)
        in the shown world, with the goal of the decision-point scene (or the selected
        episode's goal)."""
        sampler = self._sampler(self._expert.value if self._expert_sources() else None)
        if self._rollouts is not None:
            world, w = self._rollouts.world, self._world_index
            sel = self._episodes[int(np.clip(self._episode.value, 0, len(self._episodes) - 1))]
            goal = torch.as_tensor(self._rollouts.goals[sel : sel + 1], dtype=torch.float32)
        else:
            world, w = decision_point_world(self.config.decision), 0
            goal = torch.tensor([[self.config.decision.goal_x, self.config.decision.obstacle[1]]])
        pose = torch.tensor([[float(xy[0]), float(xy[1]), float(yaw)]])
        scan = world.scan(pose[:, :2], pose[:, 2], torch.tensor([w]), NUM_RAYS, SCAN_RANGE)
        v = sampler(scan, body_state(pose, torch.zeros(1, 3), goal), samples)[0]
        labels, _, sep = two_means(v)
        self.server.scene.add_line_segments(
            "/place/heading",
            np.array([[[xy[0], xy[1], 0.2], [xy[0] + 0.6 * math.cos(yaw), xy[1] + 0.6 * math.sin(yaw), 0.2]]], np.float32),
            (250, 204, 21), thickness=0.05,
        )
        origin = np.array([float(xy[0]), float(xy[1]), 1.5])
        self._add_velocity_cloud("/place/v_ref", v.numpy(), labels.numpy(), origin, "v_ref here")
        w0 = float((labels == 0).float().mean())
        self._dp_text.content = f"placed robot: weights left {w0:.2f} / right {1 - w0:.2f}, separation {sep:.1f}"
        return v.numpy()

    def _clear(self, *prefixes: str) -> None:
        names = [n for n in self.server.scene._handle_from_node_name if n.startswith(prefixes)]
        for name in names:
            handle = self.server.scene._handle_from_node_name.get(name)
            if handle is not None:
                handle.remove()
        if "/rollout" in prefixes:
            self._robots = None
            self._rays = None


def start_viewer(
    host: str = "127.0.0.1",
    port: int = 8080,
    runs_root: Path | str | None = None,
    experts: Mapping[str, Any] | None = None,
    refiner: Callable[[torch.Tensor, torch.Tensor], torch.Tensor] | None = None,
    config: ViewerConfig | None = None,
    verbose: bool = False,
) -> Viewer:
    """Start the viewer's own viser server (own thread, own port) and return its handle.

    Args:
        host, port: where viser listens (port 0 is not supported by viser; pick a free one).
        runs_root: folder with run folders holding `trajectories.npz` (see cenav.viz.rollouts).
        experts: name -> checkpoint path (or a loaded expert) for the decision-point view.
        refiner: deployed refiner `act(scan, state)` for v_final.
        config: full configuration (overrides the three arguments above when given).
        verbose: let viser log its start-up banner.
    """
    cfg = config or ViewerConfig(
        runs_root=Path(runs_root) if runs_root is not None else None,
        experts=dict(experts or {}),
        refiner=refiner,
    )
    server = viser.ViserServer(host=host, port=port, label="CE-Nav viewer", verbose=verbose)
    server.scene.set_up_direction("+z")
    return Viewer(server, cfg)
