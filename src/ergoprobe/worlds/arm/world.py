"""The simulated Baxter arm as a :class:`~ergoprobe.worlds.base.World`: MuJoCo at the
physics rate, eSAC's acceleration turned into joint torques, contact felt only through the
measured joint torques (momentum observer), and the probe position measured by forward
kinematics of biased, noisy encoders.

The algorithm works in the scene's units: the scene's workspace maps onto a square of the
table (:class:`~ergoprobe.worlds.arm.mjcf.TableMap`). MuJoCo is imported when an arm is
built; everything MuJoCo knows (true joint states, the contact list) goes to
``Reading.info`` and :meth:`Arm.evaluation` only.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from types import ModuleType
from typing import TYPE_CHECKING, Any

import numpy as np

from ergoprobe._types import Array, Vector
from ergoprobe.dynamics import DoubleIntegrator
from ergoprobe.errors import ConfigError
from ergoprobe.world.scene import Scene
from ergoprobe.worlds.arm.config import ArmConfig
from ergoprobe.worlds.arm.control import Gains, TaskModel, orientation_error, task_model
from ergoprobe.worlds.arm.evaluate import detection_metrics
from ergoprobe.worlds.arm.kinematics import JOINT_RANGE, TORQUE_LIMIT, UNTUCKED
from ergoprobe.worlds.arm.mjcf import TableMap, object_of_geom, scene_xml
from ergoprobe.worlds.arm.observer import ContactDetector, MomentumObserver
from ergoprobe.worlds.base import Reading, check_control

if TYPE_CHECKING:
    from ergoprobe.config import RunConfig


def import_mujoco() -> ModuleType:
    """MuJoCo, or a one-line :class:`ConfigError` saying how to install it."""
    from ergoprobe.worlds.arm.render import choose_gl

    choose_gl()  # MuJoCo reads MUJOCO_GL when first imported
    try:
        import mujoco
    except ImportError:
        raise ConfigError("the arm world needs MuJoCo: pip install 'ergoprobe[arm]'", key="world") from None
    return mujoco


@dataclass
class ModelState:
    """The robot model evaluated at a (measured) joint state.

    Attributes
    ----------
    M : (7, 7) mass matrix.  c : (7,) bias torques (Coriolis, gravity, joint damping).
    J : (6, 7) tip Jacobian, position rows first.  MinvJt : (7, 6) ``M^-1 J^T``.
    p : (3,) tip position.  R : (3, 3) flange orientation.
    """

    M: Array
    c: Vector
    J: Array
    MinvJt: Array
    p: Vector
    R: Array


class RobotModel:
    """The arm's own dynamic model, evaluated where the encoders say the arm is (what a
    robot's controller can compute; it never sees the true state)."""

    def __init__(self, mj: ModuleType, model: Any):
        self.mj, self.m = mj, model
        self.d = mj.MjData(model)
        self.tip = model.site("tip").id
        self.flange = model.site("flange").id
        self.damping = np.asarray(model.dof_damping)
        self._M = np.zeros((model.nv, model.nv))
        self._jac = np.zeros((6, model.nv))
        self._c = np.zeros(model.nv)
        self._MinvJ = np.zeros((6, model.nv))

    def evaluate(self, q: Vector, qd: Vector) -> ModelState:
        """Mass matrix, bias, Jacobian and tip pose at ``(q, qd)``, without collision detection.

        The arrays are the model's buffers, valid until the next call.
        """
        mj, m, d = self.mj, self.m, self.d
        d.qpos[:], d.qvel[:] = q, qd
        mj.mj_kinematics(m, d)
        mj.mj_comPos(m, d)
        mj.mj_crb(m, d)
        mj.mj_comVel(m, d)
        if hasattr(d, "qM"):  # MuJoCo 3: mj_fullM(m, dst, M)
            mj.mj_fullM(m, self._M, d.qM)
        else:  # MuJoCo 4: mj_fullM(m, d, dst)
            mj.mj_fullM(m, d, self._M)
        mj.mj_rne(m, d, 0, self._c)
        mj.mj_jacSite(m, d, self._jac[:3], self._jac[3:], self.tip)
        mj.mj_factorM(m, d)
        mj.mj_solveM(m, d, self._MinvJ, self._jac)  # rows: M^-1 J_i, with MuJoCo's factorisation
        c = self._c + self.damping * qd
        R = d.site_xmat[self.flange].reshape(3, 3)
        return ModelState(self._M, c, self._jac, self._MinvJ.T, d.site_xpos[self.tip], R)

    def pose(self, q: Vector) -> tuple[Vector, Array, Array]:
        """Tip position ``(3,)``, flange orientation ``(3, 3)`` and tip Jacobian ``(6, 7)`` at ``q``."""
        mj, m, d = self.mj, self.m, self.d
        d.qpos[:] = q
        mj.mj_kinematics(m, d)
        mj.mj_comPos(m, d)
        mj.mj_jacSite(m, d, self._jac[:3], self._jac[3:], self.tip)
        return d.site_xpos[self.tip].copy(), d.site_xmat[self.flange].reshape(3, 3).copy(), self._jac.copy()

    def inverse(self, p: Vector, R_d: Array, q0: Vector, iters: int = 500) -> Vector:
        """``(7,)`` joint angles within range putting the tip at ``p`` with orientation ``R_d``,
        found from ``q0`` by damped least squares; ``ValueError`` where it cannot be reached."""
        lo, hi = JOINT_RANGE[:, 0] + 1e-3, JOINT_RANGE[:, 1] - 1e-3
        q = np.clip(np.asarray(q0, float), lo, hi)
        for _ in range(iters):
            tip, R, J = self.pose(q)
            e = np.concatenate([p - tip, orientation_error(R, R_d)])
            if np.linalg.norm(e) < 1e-10:
                return q
            q = np.clip(q + J.T @ np.linalg.solve(J @ J.T + 1e-6 * np.eye(6), e), lo, hi)
        if np.linalg.norm(e[:3]) > 1e-5 or np.linalg.norm(e[3:]) > 1e-4:
            raise ValueError(f"the arm cannot put its tip at {np.round(p, 4)} (error {np.linalg.norm(e[:3]):.2g} m)")
        return q


def _leash(ref: list[float], px: float, py: float, vx: float, vy: float) -> None:
    """Keep the reference ``[x, y, vx, vy]`` within ``LEASH`` of the probe: where the motion
    is blocked the reference runs ahead and the push grows (so a contact builds force and is
    felt), but only up to a bounded force."""
    x, y, u, v = ref
    n = math.hypot(x - px, y - py)
    if n > LEASH[0]:
        f = LEASH[0] / n
        ref[0], ref[1] = px + (x - px) * f, py + (y - py) * f
    n = math.hypot(u - vx, v - vy)
    if n > LEASH[1]:
        f = LEASH[1] / n
        ref[2], ref[3] = vx + (u - vx) * f, vy + (v - vy) * f


#: A contact reading is a surface contact (``blocked``) only while the tip is not retreating
#: faster than this fraction of the back-off speed: the detector holds on for a few ticks
#: after the tip leaves (the residual decays), and those readings lie outside the surface.
PRESSING = 0.25

#: The joint torque limits as floats (the servo's clip runs in plain floats).
_LIMITS = TORQUE_LIMIT.tolist()

#: Most the reference may lead the probe: position (m) and velocity (m/s). With the
#: impedance gains this bounds the push into a blocked contact to about
#: ``k_xy 4 mm + d_xy 0.05 m/s`` (14 N) plus the feedforward.
LEASH = (0.004, 0.05)

#: The flange orientation held during probing: the tool axis (flange z) pointing down,
#: the flange x axis pointing forward.
TOOL_DOWN = np.diag([1.0, -1.0, -1.0])


def _point_only(config: RunConfig) -> None:
    """The point probe's sensing keys would be silently ignored by the arm: refuse them."""
    from ergoprobe.world.sensing import SensingConfig

    for key in ("noise", "p_drop", "position_noise", "sensing"):
        value = getattr(config, key)
        if (value != SensingConfig()) if key == "sensing" else value != 0:
            raise ConfigError(
                "the arm world models its own sensing (the arm table's noise, encoder_bias and"
                " detector keys); this key is the point probe's",
                key=key,
            )


class Arm:
    """Baxter's arm probing a 2D scene's objects as prisms on a table.

    Parameters
    ----------
    scene
        A 2D scene; its workspace maps onto the table square of ``arm.workspace`` metres.
    config
        The run configuration: ``dt`` (the control period, a whole number of physics steps)
        and the ``arm`` table; defaults if ``None``.
    """

    def __init__(self, scene: Scene, config: RunConfig | None = None):
        if config is None:
            from ergoprobe.config import RunConfig

            config = RunConfig()
        if scene.dim != 2:
            raise ConfigError(
                f"the arm world takes 2D scenes (objects on a table), got a {scene.dim}D scene", key="world"
            )
        _point_only(config)
        self.cfg: ArmConfig = config.settings("arm")
        self.h = 1.0 / self.cfg.control_rate
        self.n_sub = int(round(config.dt / self.h))
        self.n_phys = int(round(self.h / self.cfg.physics_dt))
        self.n_model = int(round(self.cfg.control_rate / self.cfg.model_rate))
        if self.n_sub < 1 or abs(self.n_sub * self.h - config.dt) > 1e-9:
            raise ConfigError(f"dt = {config.dt} must be a multiple of 1 / arm.control_rate = {self.h:g} s", key="dt")
        self.scene, self.map = scene, TableMap.of(scene, self.cfg)
        self._origin = tuple(self.map.origin.tolist())
        self.dynamics = DoubleIntegrator(2)
        self.bounds, self.dim, self.n_u, self.dt = scene.bounds, 2, 2, config.dt
        #: the tip sphere's radius in scene units: readings are at its centre (the
        #: Explorer shrinks its estimate by it)
        self.probe_radius = self.cfg.tip_radius / self.map.scale
        #: the tip position comes through biased encoders (the odometry error), which the
        #: configuration does not state: no tangent-line step on it
        self.exact_positions = not self.cfg.noise
        self.mj = import_mujoco()
        self.xml = scene_xml(scene, self.cfg, self.map)
        self.model = self.mj.MjModel.from_xml_string(self.xml)
        self.data = self.mj.MjData(self.model)
        self.robot = RobotModel(self.mj, self.model)
        self.gains = Gains()
        self._object_of = object_of_geom([self.model.geom(i).name for i in range(self.model.ngeom)])
        self._tip_geom = self.model.geom("tip").id
        self._jac_true = np.zeros((3, self.model.nv))
        self._posture()
        self._rng: np.random.Generator | None = None

    def _posture(self) -> None:
        """The null-space posture and the held flange orientation: the tool pointing down at
        the table square's centre."""
        c = np.array([*self.cfg.center, self.cfg.tip_z])
        self.R_d = TOOL_DOWN
        try:
            self.q_nominal = self.robot.inverse(c, self.R_d, UNTUCKED)
        except ValueError as exc:
            raise ConfigError(f"{exc}: move the table square within reach", key="arm.center") from None
        #: ``[q - q0; qd; 1; tau]``: what the task model's ``B`` multiplies each update
        self._z = np.zeros(22)
        self._z[14] = 1.0
        self._D = np.diag(self.robot.damping)
        lo, hi = self.map.to_table(self.bounds[:, 0]), self.map.to_table(self.bounds[:, 1])
        self._box = np.stack([lo + self.cfg.tip_radius, hi - self.cfg.tip_radius]).tolist()

    # -- the World protocol ------------------------------------------------------------------

    def reset(self, seed: int | None = None) -> Reading:
        """Put the arm at rest with the tip above the scene's start; draw the encoder bias."""
        self._rng = np.random.default_rng(seed)
        cfg, mj, d = self.cfg, self.mj, self.data
        self._bias = self._rng.uniform(-1, 1, 7) * cfg.encoder_bias if cfg.noise else np.zeros(7)
        self._noise_sd = np.repeat([cfg.joint_noise, cfg.velocity_noise, cfg.torque_noise], 7)
        start = np.array([*self.map.to_table(self.scene.start), cfg.tip_z])
        mj.mj_resetData(self.model, d)
        d.qpos[:] = self.robot.inverse(start, self.R_d, self.q_nominal)
        mj.mj_forward(self.model, d)
        self._k, self._tau = 0, [0.0] * 7
        self._backoff_until, self._normal, self._pressed = -1.0, (0.0, 0.0), None
        q, qd = self._sense(np.concatenate([self._bias, np.zeros(14)]))
        st = self.robot.evaluate(q, qd)
        self.observer = MomentumObserver(cfg.observer_gain, self.h)
        self.observer.reset(st.M, qd)
        self._model, self._i = self._task_model(q, qd), 0
        self.detector = ContactDetector(cfg.force_on, cfg.force_off, cfg.baseline_tau, self.h)
        self._meas = (*st.p[:2].tolist(), *(st.J[:2] @ qd).tolist())  # measured x, y, vx, vy
        self._ref = list(self._meas)
        self._log: dict[str, list[Any]] = {"true": [], "detected": [], "ee_err": [], "qpos": []}
        return self._reading(False, False, -1)

    def step(self, u: Vector) -> Reading:
        """Hold the probe acceleration ``u`` (scene units/s^2) for one control period."""
        if self._rng is None:
            raise RuntimeError("Arm.step before reset(seed)")
        u = check_control(u, 2)
        ref = self._ref
        ux, uy = u.tolist()
        a_cmd = (self.map.scale * ux, self.map.scale * uy)
        detected = False
        obj = -2
        self._pressed: tuple[float, float] | None = None
        for noise in self._noise():
            detected |= self._substep(a_cmd, ref, noise)
            if self.data.ncon:
                obj = max(obj, self._true_contact())
        touched = obj >= -1
        self._k += 1
        return self._reading(detected, touched, obj)

    # -- one physics step ------------------------------------------------------------------

    def _noise(self) -> Array:
        """``(n_sub, 21)`` measurement errors of one tick: joint angles (the encoder bias
        plus white noise), velocities, torques."""
        if not self.cfg.noise:
            return np.zeros((self.n_sub, 21))
        out = self._rng.normal(0.0, 1.0, (self.n_sub, 21))
        out *= self._noise_sd
        out[:, :7] += self._bias
        return out

    def _sense(self, noise: Vector) -> tuple[Vector, Vector]:
        """Measured joint angles (biased, noisy encoders) and velocities; ``noise`` ``(21,)``
        as from :meth:`_noise`."""
        d = self.data
        return d.qpos + noise[:7], d.qvel + noise[7:14]

    def _substep(self, a_cmd: tuple[float, float], ref: list[float], noise: Vector) -> bool:
        """Sense, observe, react to contact, command torques, step MuJoCo to the next update.

        ``a_cmd`` is eSAC's acceleration (m/s^2); ``ref`` the probe's planar reference
        ``[x, y, vx, vy]`` (metres, m/s), advanced in place. The robot model is updated
        every ``n_model`` updates (:class:`~ergoprobe.worlds.arm.control.TaskModel`); in
        between the servo applies its linear maps to the measured joint state, in plain
        floats where numpy's per-call cost would dominate.
        """
        cfg, g, h = self.cfg, self.gains, self.h
        q, qd = self._sense(noise)
        tm = self._model
        refresh = self._i % self.n_model == 0
        if refresh:
            M_prev = tm.B[:7, 7:14]
            tm = self._model = self._task_model(q, qd)
        self._i += 1
        z = self._z  # [q - q0; qd; 1; measured torque]
        np.subtract(q, tm.q0, out=z[:7])
        z[7:14] = qd
        z[15:] = self._tau
        z[15:] += noise[14:]
        Bz = (tm.B @ z).tolist()
        p = Bz[:7]  # the momentum
        r = self.observer.update_momentum(p, (M_prev @ qd).tolist() if refresh else p, Bz[26:])
        fx, fy, _ = (tm.G @ r).tolist()
        was = self.detector.active
        on = self.detector.update(fx, fy)
        t = self.data.time
        if on:
            fx, fy = self.detector.force
            mag = max(self.detector.magnitude, 1e-12)
            self._normal = (fx / mag, fy / mag)  # the object pushes the tip outwards
            if not was:
                self._backoff_until = t + cfg.backoff_time
        px, py, pz, ex, ey, ez, vx, vy, vz, wx, wy, wz = Bz[7:19]  # pose and twist
        if on and vx * self._normal[0] + vy * self._normal[1] < PRESSING * cfg.backoff_speed:
            self._pressed = (px, py)  # felt while not yet retreating: the tip is at the surface
        if was and not on:  # released: track from where the probe is
            ref[:] = [px, py, vx, vy]
        ax, ay = a_cmd
        if on or t < self._backoff_until:
            ax, ay = self._yield(ax, ay, ref, px, py, t)
        ref[2] += ax * h
        ref[3] += ay * h
        ref[0] += ref[2] * h
        ref[1] += ref[3] * h
        self._walls(ref)
        _leash(ref, px, py, vx, vy)
        self._meas = (px, py, vx, vy)
        F_tip = (g.k_xy * (ref[0] - px) + g.d_xy * (ref[2] - vx), g.k_xy * (ref[1] - py) + g.d_xy * (ref[3] - vy), 0.0)
        kr, dr = g.kp_rot, g.kd_rot
        a_z = g.kp_z * (cfg.tip_z - pz) - g.kd_z * vz
        v = [ax, ay, a_z, kr * ex - dr * wx, kr * ey - dr * wy, kr * ez - dr * wz, *F_tip]
        self._tau = [
            min(max(a + b, -lim), lim)
            for a, b, lim in zip((tm.T @ v).tolist(), Bz[19:26], _LIMITS, strict=True)
        ]
        self.data.ctrl[:] = self._tau
        self.mj.mj_step(self.model, self.data, self.n_phys)
        return on

    def _task_model(self, q: Vector, qd: Vector) -> TaskModel:
        """The robot model at the measured joint state ``(q, qd)``."""
        st = self.robot.evaluate(q, qd)
        return task_model(st, st.c - self.robot.damping * qd, self._D, q, self.q_nominal, self.R_d, self.gains)

    def _yield(self, ax: float, ay: float, ref: list[float], px: float, py: float, t: float) -> tuple[float, float]:
        """Stop pushing into a detected contact: no inward acceleration or reference
        velocity, a retreat along the normal while backing off, and the reference pulled
        back to the tip when the force passes the limit. Returns the acceleration."""
        nx, ny = self._normal
        an = min(0.0, ax * nx + ay * ny)
        ax, ay = ax - an * nx, ay - an * ny
        vn = min(0.0, ref[2] * nx + ref[3] * ny)
        ref[2], ref[3] = ref[2] - vn * nx, ref[3] - vn * ny
        if t < self._backoff_until:
            an = ax * nx + ay * ny
            ax, ay = ax - an * nx, ay - an * ny
            dv = self.cfg.backoff_speed - (ref[2] * nx + ref[3] * ny)
            ref[2], ref[3] = ref[2] + dv * nx, ref[3] + dv * ny
        if self.detector.magnitude > self.cfg.force_limit:
            back = max(0.0, (px - ref[0]) * nx + (py - ref[1]) * ny)
            ref[0], ref[1] = ref[0] + back * nx, ref[1] + back * ny
        return ax, ay

    def _walls(self, ref: list[float]) -> None:
        """Keep the reference inside the table square (the point probe's walls)."""
        (x0, y0), (x1, y1) = self._box
        if not x0 <= ref[0] <= x1:
            ref[0], ref[2] = min(max(ref[0], x0), x1), 0.0
        if not y0 <= ref[1] <= y1:
            ref[1], ref[3] = min(max(ref[1], y0), y1), 0.0

    def _true_contact(self) -> int:
        """The object the tip touches in MuJoCo now (``-1``: the table or an arm part, ``-2``: nothing)."""
        d, tip = self.data, self._tip_geom
        hit = -2
        for i in range(d.ncon):
            c = d.contact[i]
            if c.geom1 == tip or c.geom2 == tip:
                hit = max(hit, self._object_of(c.geom2 if c.geom1 == tip else c.geom1))
        return hit

    # -- readings and truth ----------------------------------------------------------------

    def _reading(self, detected: bool, touched: bool, obj: int) -> Reading:
        """The reading after a tick, in scene units, and its truth."""
        d, tm = self.data, self.map
        p_true = d.site_xpos[self.robot.tip].tolist()
        self.mj.mj_jacSite(self.model, d, self._jac_true, None, self.robot.tip)
        vx_true, vy_true = (self._jac_true[:2] @ d.qvel).tolist()
        px, py, vx, vy = self._meas
        blocked = self._pressed is not None
        cx, cy = self._pressed if blocked else (px, py)
        hit = touched and obj >= 0
        log = self._log
        log["true"].append(hit)
        log["detected"].append(detected)
        log["ee_err"].append(math.hypot(px - p_true[0], py - p_true[1]))
        log["qpos"].append(d.qpos.astype(np.float32))
        s = 1.0 / tm.scale
        ox, oy = self._origin
        return Reading(
            t=self._k * self.dt,
            x=np.array([(px - ox) * s, (py - oy) * s, vx * s, vy * s]),
            points=np.array([[(cx - ox) * s, (cy - oy) * s]]),
            labels=np.array([int(detected)], dtype=np.int8),
            blocked=np.array([blocked]),
            normal=np.array([self._normal]) if blocked else None,
            info={
                "x": np.array([(p_true[0] - ox) * s, (p_true[1] - oy) * s, vx_true * s, vy_true * s]),
                "contact": bool(hit),
                "object": obj,
                "tip_z": p_true[2],
            },
        )

    def arrays(self) -> dict[str, np.ndarray]:
        """Arrays of the last run for the result file: ``arm_qpos`` ``(T, 7)``, the true joint
        angles at each reading (to render the arm afterwards)."""
        return {"arm_qpos": np.array(self._log["qpos"], dtype=np.float32)}

    def evaluation(self) -> dict[str, Any]:
        """Truth metrics of the last run: contact detection against MuJoCo's contacts and the
        error of the measured tip position."""
        log = self._log
        out = detection_metrics(np.array(log["true"]), np.array(log["detected"]), self.dt)
        return {
            "contact_detection": out,
            "ee_position_error_mm_median": 1e3 * float(np.median(log["ee_err"])),
        }
