"""HummingbirdPlant: the AscTec Hummingbird quadrotor in MuJoCo on a cascaded controller.

Model: cenav/embodiments/mjcf/hummingbird.xml (ours; mass, arm length, inertia and rotor
constants of the RotorS simulator's hummingbird, cited there). The quadrotor flies at a fixed
altitude and takes the same 2-D body-velocity commands as the ground robots (the paper's
2.5-D simplification, §4.1). Per physics step (500 Hz) the controller does:

1. velocity PI in the heading frame:  a_h = k_v e_v + k_vi int(e_v),  e_v = v_cmd - v_h,
   |a_h| <= a_max, rotated to the world frame a_xy = R_z(psi) a_h;
2. altitude PID:  a_z = k_z (z_ref - z) - k_zd v_z + k_zi int(z_ref - z);
3. thrust and attitude (geometric, Lee et al. 2010):  f = m (a_xy, g + a_z),
   T = f . b3,  b3_d = f / |f|,  b1_d from the yaw reference psi_ref (integral of vyaw);
4. attitude P -> body rates:  w_d = -k_att e_R + R^T (0, 0, vyaw),
   e_R = vee(R_d^T R - R^T R_d) / 2;
5. body-rate P:  tau = J k_w (w_d - w) + w x J w;
6. mixer ("+" frame, rotors front, left, back, right; l arm, k_m moment constant):
   F_0 = T/4 - tau_y/(2l) + tau_z/(4k_m),  F_2 = T/4 + tau_y/(2l) + tau_z/(4k_m),
   F_1 = T/4 + tau_x/(2l) - tau_z/(4k_m),  F_3 = T/4 - tau_x/(2l) - tau_z/(4k_m),
   clipped to [0, F_max]; the rotors follow with the model's first-order thrust lag.
Rotor drag (RotorS rotor_drag_coefficient c_d = 8.06428e-05 N s/m per rad/s):
F_drag = -c_d sum_i w_i v_perp, w_i = sqrt(F_i / k_f), applied to the body.

References: T. Lee, M. Leok, N. H. McClamroch, "Geometric tracking control of a quadrotor
UAV on SE(3)", CDC 2010; RotorS (Furrer et al. 2016), hummingbird.xacro.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from importlib.resources import files
from pathlib import Path

import mujoco
import numpy as np
from numpy.typing import NDArray

from cenav.embodiments.mujoco_plant import MujocoPlant
from cenav.embodiments.plant import VelocityLimits
from cenav.world.world import World

__all__ = ["HUMMINGBIRD_MJCF", "HummingbirdGains", "HummingbirdPlant"]

HUMMINGBIRD_MJCF = Path(str(files("cenav.embodiments") / "mjcf" / "hummingbird.xml"))
ARM = 0.17  # [m] RotorS arm_length
K_F = 8.54858e-06  # [kg m] RotorS motor_constant, F = k_f w^2
K_M = 0.016  # [m] RotorS moment_constant, yaw torque = k_m F
F_MAX = K_F * 838.0**2  # [N] per rotor, RotorS max_rot_velocity 838 rad/s
C_DRAG = 8.06428e-05  # [N s / m per rad/s] RotorS rotor_drag_coefficient
GRAVITY = 9.81  # [m/s^2]


@dataclass(frozen=True)
class HummingbirdGains:
    """Gains of the cascaded controller (module docstring); ours, tuned in MuJoCo.

    Attributes:
        altitude: fixed flight altitude z_ref [m].
        k_v: velocity P gain [1/s].
        k_vi: velocity I gain [1/s^2].
        v_int_max: bound of the velocity integral [m].
        a_max: largest horizontal acceleration demand [m/s^2] (~27 deg tilt).
        k_z: altitude P gain [1/s^2].
        k_zd: altitude D gain [1/s].
        k_zi: altitude I gain [1/s^3].
        k_att: attitude P gain, attitude error -> body rate [1/s].
        k_w: body-rate P gain [1/s].
        yaw_lead_max: largest lead of the yaw reference over the yaw [rad].
        crash_altitude_error: |z - z_ref| over which the flight counts as a crash [m].
        crash_tilt: roll or pitch over which the flight counts as a crash [rad].
    """

    altitude: float = 1.0  # [m]
    k_v: float = 2.5  # [1/s]
    k_vi: float = 1.0  # [1/s^2]
    v_int_max: float = 1.0  # [m]
    a_max: float = 5.0  # [m/s^2]
    k_z: float = 8.0  # [1/s^2]
    k_zd: float = 5.0  # [1/s]
    k_zi: float = 2.0  # [1/s^3]
    k_att: float = 8.0  # [1/s]
    k_w: float = 25.0  # [1/s]
    yaw_lead_max: float = 0.5  # [rad]
    crash_altitude_error: float = 0.5  # [m]
    crash_tilt: float = 1.0  # [rad]


class _FlightState:
    """One env's controller state: velocity and altitude integrals, yaw reference."""

    def __init__(self, yaw: float, body: int = 1, mass: float = 0.0,
                 inertia: NDArray[np.float64] | None = None) -> None:
        self.body, self.mass = body, mass  # airframe body id, subtree mass [kg]
        self.inertia = np.zeros(3) if inertia is None else inertia  # principal [kg m^2]
        self.v_int = np.zeros(2)
        self.z_int = 0.0
        self.yaw_ref = yaw


def _cross(a: NDArray[np.float64], b: NDArray[np.float64]) -> NDArray[np.float64]:
    """a x b of two (3,) vectors (np.cross costs ~25 us a call on the hot path)."""
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2],
                     a[0] * b[1] - a[1] * b[0]])


def _vee(m: NDArray[np.float64]) -> NDArray[np.float64]:
    """(3,) vector of a skew-symmetric (3, 3) matrix."""
    return np.array([m[2, 1], m[0, 2], m[1, 0]])


class HummingbirdPlant(MujocoPlant):
    """E AscTec Hummingbirds in MuJoCo at a fixed altitude (module docstring).

    Args:
        num_envs: E.
        world: the worlds whose boxes the quadrotors may be placed among (`place`).
        seed: unused by the deterministic physics; kept for the plant factories' signature.
        gains: the cascaded controller's gains.
    """

    name = "hummingbird"
    limits = VelocityLimits(1.5, 1.5, 1.57)  # as the hummingbird profile (Table tab:dwa_params)
    radius = 0.27  # [m] half the 0.54 m rotor span, as the hummingbird profile
    box_height = 3.0  # [m] above the flight altitude

    def __init__(
        self, num_envs: int, world: World | None = None, seed: int = 0,
        gains: HummingbirdGains = HummingbirdGains(),
    ) -> None:
        self.gains = gains
        self._flight = [_FlightState(0.0) for _ in range(num_envs)]
        super().__init__(num_envs, world=world, seed=seed)

    @property
    def base_body(self) -> str:
        """The airframe."""
        return "base"

    def robot_spec(self) -> mujoco.MjSpec:
        """The Hummingbird MJCF (with its floor)."""
        return mujoco.MjSpec.from_file(str(HUMMINGBIRD_MJCF))

    def reset_data(
        self, env: int, model: mujoco.MjModel, data: mujoco.MjData, x: float, y: float, yaw: float
    ) -> None:
        """Hover at rest at (x, y, altitude) heading yaw, rotors at hover thrust."""
        data.qpos[0:3] = [x, y, self.gains.altitude]
        data.qpos[3:7] = [math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)]
        body = model.body("base").id
        mass = float(model.body_subtreemass[body])
        data.act[:] = mass * GRAVITY / 4
        data.ctrl[:] = mass * GRAVITY / 4
        self._flight[env] = _FlightState(yaw, body, mass, model.body_inertia[body].copy())

    def _rotor_thrusts(
        self, s: _FlightState, model: mujoco.MjModel, data: mujoco.MjData,
        command: NDArray[np.float64], dt: float,
    ) -> NDArray[np.float64]:
        """Rotor thrusts (4,) [N] of the cascade (module docstring, steps 1-6)."""
        g = self.gains
        mass, inertia = s.mass, s.inertia
        rot = data.xmat[s.body].reshape(3, 3)
        vel, omega = data.qvel[0:3], data.qvel[3:6]  # world linear, body angular (free joint)
        psi = math.atan2(rot[1, 0], rot[0, 0])
        c, sn = math.cos(psi), math.sin(psi)
        # 1. velocity PI in the heading frame
        v_h = np.array([c * vel[0] + sn * vel[1], -sn * vel[0] + c * vel[1]])
        e_v = command[:2] - v_h
        s.v_int = np.clip(s.v_int + e_v * dt, -g.v_int_max, g.v_int_max)
        a_h = g.k_v * e_v + g.k_vi * s.v_int
        norm = float(np.linalg.norm(a_h))
        if norm > g.a_max:
            a_h *= g.a_max / norm
        a_xy = np.array([c * a_h[0] - sn * a_h[1], sn * a_h[0] + c * a_h[1]])
        # 2. altitude PID
        e_z = g.altitude - float(data.qpos[2])
        s.z_int = float(np.clip(s.z_int + e_z * dt, -1.0, 1.0))
        a_z = g.k_z * e_z - g.k_zd * float(vel[2]) + g.k_zi * s.z_int
        # 3. thrust and desired attitude
        f = mass * np.array([a_xy[0], a_xy[1], GRAVITY + a_z])
        thrust = float(f @ rot[:, 2])
        s.yaw_ref = psi + float(np.clip(
            math.remainder(s.yaw_ref + command[2] * dt - psi, 2 * math.pi),
            -g.yaw_lead_max, g.yaw_lead_max))
        b3 = f / np.linalg.norm(f)
        b1c = np.array([math.cos(s.yaw_ref), math.sin(s.yaw_ref), 0.0])
        b2 = _cross(b3, b1c)
        b2 /= np.linalg.norm(b2)
        r_d = np.column_stack([_cross(b2, b3), b2, b3])
        # 4. attitude -> body rates; 5. body rates -> torques
        e_r = 0.5 * _vee(r_d.T @ rot - rot.T @ r_d)
        w_d = -g.k_att * e_r + rot.T @ np.array([0.0, 0.0, command[2]])
        tau = inertia * g.k_w * (w_d - omega) + _cross(omega, inertia * omega)
        # 6. mixer
        t4, tx, ty, tz = thrust / 4, tau[0] / (2 * ARM), tau[1] / (2 * ARM), tau[2] / (4 * K_M)
        rotors = np.array([t4 - ty + tz, t4 + tx - tz, t4 + ty + tz, t4 - tx - tz])
        return np.clip(rotors, 0.0, F_MAX)

    def advance(
        self, env: int, model: mujoco.MjModel, data: mujoco.MjData, command: NDArray[np.float64],
        duration: float,
    ) -> None:
        """Run the cascade and the physics at the model's timestep for `duration`."""
        s = self._flight[env]
        dt = float(model.opt.timestep)
        body = s.body
        for _ in range(max(1, round(duration / dt))):  # physics steps (time)
            data.ctrl[:] = self._rotor_thrusts(s, model, data, command, dt)
            # rotor drag on the body, from the rotors' actual (lagged) thrust
            rot = data.xmat[body].reshape(3, 3)
            vel = data.qvel[0:3]
            v_perp = vel - (vel @ rot[:, 2]) * rot[:, 2]
            spin = float(np.sqrt(np.clip(data.act, 0.0, None) / K_F).sum())
            data.xfrc_applied[body, :3] = -C_DRAG * spin * v_perp
            mujoco.mj_step(model, data)

    def has_fallen(self, model: mujoco.MjModel, data: mujoco.MjData) -> bool:
        """Altitude off by crash_altitude_error, or tilted past crash_tilt (crash)."""
        _, _, _, roll, pitch = self.base_pose(data)
        off = abs(float(data.qpos[2]) - self.gains.altitude)
        return off > self.gains.crash_altitude_error or max(abs(roll), abs(pitch)) > self.gains.crash_tilt
