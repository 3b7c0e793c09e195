"""The arm's torque controller: task-space inverse dynamics at the physics rate with gravity
compensation from the robot's model, the probe held at its height and orientation, a
posture kept in the null space, torques clipped to the joint limits.

Depends on numpy; the model quantities (``M``, ``c``, ``J``) come from
:class:`ergoprobe.worlds.arm.world.RobotModel`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from scipy.linalg.lapack import dposv

from ergoprobe._types import Array, Vector
from ergoprobe.worlds.arm.kinematics import TORQUE_LIMIT

if TYPE_CHECKING:
    from ergoprobe.worlds.arm.world import ModelState


@dataclass(frozen=True)
class Gains:
    """Gains of the task and posture loops: the probe's horizontal reference is tracked by
    an impedance (a spring ``k_xy`` N/m and a damper ``d_xy`` N s/m acting as a force at the
    tip, so a blocked probe pushes with a known force); height, orientation and posture
    by proportional (1/s^2) and derivative (1/s) acceleration gains."""

    k_xy: float = 2000.0
    d_xy: float = 120.0
    kp_z: float = 900.0
    kd_z: float = 60.0
    kp_rot: float = 400.0
    kd_rot: float = 40.0
    kp_null: float = 20.0
    kd_null: float = 8.0
    damping: float = 1e-3


def orientation_error(R: Array, R_d: Array) -> Vector:
    """``(3,)`` rotation vector (small-angle) taking ``R`` ``(3, 3)`` to ``R_d``.

    ``1/2 sum_i r_i x r_d,i = vee(E - E^T) / 2`` with ``E = R_d R^T`` (``r_i``: the columns).
    """
    E = R_d @ R.T
    return 0.5 * np.array([E[2, 1] - E[1, 2], E[0, 2] - E[2, 0], E[1, 0] - E[0, 1]])


def task_torque(
    M: Array,
    c: Vector,
    J: Array,
    MinvJt: Array | None,
    a_task: Vector,
    F_tip: Vector,
    qdd_null: Vector,
    damping: float,
) -> Vector:
    """Joint torques ``(n,)`` of operational-space control (Khatib 1987) for the task
    acceleration ``a_task`` ``(6,)``, with gravity compensation and a null-space posture.

    ``Lambda = (J M^-1 J^T)^-1``,
    ``tau = J^T (Lambda a_task + [F_tip, 0]) + (I - J^T Jbar^T) M qdd_null + c`` with the
    dynamically consistent inverse ``Jbar = M^-1 J^T Lambda`` (a plain pseudo-inverse would
    spend a blocked push on null-space motion). ``F_tip`` ``(3,)`` is a force applied at
    the tip as such (the impedance). ``MinvJt`` ``(n, 6)`` is ``M^-1 J^T`` where the caller
    has it (from MuJoCo's factorisation), else it is solved for here. ``damping``
    regularises ``Lambda`` near singularities. The ``dJ/dt qd`` term is left out (at the
    probe's speeds it is below 1 % of the feedback). Clipped to the joint torque limits.
    """
    Minv_Jt = np.linalg.solve(M, J.T) if MinvJt is None else MinvJt
    A = J @ Minv_Jt
    A.flat[:: A.shape[0] + 1] += damping**2
    # Lambda (a - J M^-1 tau_null) with tau_null = M qdd_null, that is Lambda (a - J qdd_null):
    # the null-space term (I - J^T Jbar^T) tau_null with Jbar^T = Lambda J M^-1
    _, wrench, info = dposv(A, a_task - J @ qdd_null)
    if info != 0:  # not positive definite (cannot happen with damping > 0): solve it plainly
        wrench = np.linalg.solve(A, a_task - J @ qdd_null)
    wrench[:3] += F_tip
    tau = J.T @ wrench
    tau += M @ qdd_null
    tau += c
    return np.minimum(np.maximum(tau, -TORQUE_LIMIT, out=tau), TORQUE_LIMIT, out=tau)



@dataclass(frozen=True)
class TaskModel:
    """The arm's model frozen at one measured joint state ``q0``, as the affine maps the
    servo applies between model updates (the model is updated at ``arm.model_rate``, the
    servo at ``arm.control_rate``; :func:`task_model` builds it).

    With ``dq = q - q0`` and ``z = [dq; qd; 1; tau]`` ``(3n + 1,)`` (``tau`` the measured joint
    torques), one product ``B z`` gives, in this order:

    - the momentum ``M qd`` ``(n)``;
    - the tip position ``p0 + J_pos dq`` ``(3)`` and the orientation error
      ``e0 - L J_rot dq`` ``(3)``, ``L = (tr(E0) I - E0^T) / 2`` with ``E0 = R_d R0^T`` (first
      order: the model is refreshed long before the second-order terms, about ``|dq|^2``,
      reach the encoders' noise);
    - the tip twist ``J qd`` ``(6)``;
    - the torque besides the task's: ``tau0 - kp_null N dq + (D - kd_null N) qd`` ``(n)``;
    - the momentum observer's net torque ``tau - c0 - D qd`` ``(n)``.

    Here ``N = M - J^T Lambda J``, ``tau0 = c0 + kp_null N (q_n - q0)``, ``c0`` the bias
    torques without the joint damping ``D``. The operational-space torque of
    :func:`task_torque` with the posture ``qdd_null = kp_null (q_n - q) - kd_null qd`` is
    then ``T [a_task; F_tip]`` plus the fourth block, before the torque limits, with
    ``T = [J^T Lambda | J_pos^T]``.

    Attributes
    ----------
    q0 : (n,) the joint state the model is evaluated at.
    B : (3 n + 12, 3 n + 1) the product above.  T : (n, 9) the task torque map.
    G : (3, n) ``pinv(J_pos^T)``: the tip force that explains a joint residual.
    """

    q0: Array
    B: Array
    T: Array
    G: Array


def task_model(
    st: ModelState, c0: Vector, D: Array, q0: Vector, q_nominal: Vector, R_d: Array, gains: Gains
) -> TaskModel:
    """:class:`TaskModel` of the model state ``st`` at ``q0`` ``(n,)``: ``c0`` ``(n,)`` its
    bias torques without the joint damping ``D`` ``(n, n)``, ``R_d`` the held flange
    orientation. (It runs at the model rate: the constant blocks come from a template.)"""
    J, M = st.J, st.M
    n = M.shape[0]
    A = J @ st.MinvJt
    A += gains.damping**2 * _EYE6
    _, Lam, info = dposv(A, _EYE6)
    if info != 0:  # not positive definite (cannot happen with damping > 0)
        Lam = np.linalg.inv(A)
    P = J.T @ Lam
    N = M - P @ J
    E0 = R_d @ st.R.T
    (e00, e01, e02), (e10, e11, e12), (e20, e21, e22) = E0.tolist()
    L = 0.5 * (E0.T - (e00 + e11 + e22) * _EYE3)  # -(tr(E0) I - E0^T) / 2
    dq, qd, one = slice(0, n), slice(n, 2 * n), 2 * n
    B = _template(n, D)
    B[:n, qd] = M
    B[n : n + 3, dq] = J[:3]
    B[n : n + 3, one] = st.p
    B[n + 3 : n + 6, dq] = L @ J[3:]
    B[n + 3 : n + 6, one] = (0.5 * (e21 - e12), 0.5 * (e02 - e20), 0.5 * (e10 - e01))  # orientation_error
    B[n + 6 : n + 12, qd] = J
    servo = B[n + 12 : 2 * n + 12]
    servo[:, dq] = -gains.kp_null * N
    servo[:, qd] = D - gains.kd_null * N
    servo[:, one] = c0 + gains.kp_null * (N @ (q_nominal - q0))
    B[2 * n + 12 :, one] = -c0
    T = np.empty((n, 9))
    T[:, :6], T[:, 6:] = P, J[:3].T
    _, G, info = dposv(J[:3] @ J[:3].T, J[:3])
    if info != 0:  # a singular position Jacobian (out of reach)
        G = np.linalg.pinv(J[:3].T)
    return TaskModel(q0=np.array(q0, dtype=float), B=B, T=T, G=G)


_EYE6, _EYE3 = np.eye(6), np.eye(3)


def _template(n: int, D: Array) -> Array:
    """A fresh ``B`` with its constant blocks: the observer's ``-D qd + tau``."""
    B = np.zeros((3 * n + 12, 3 * n + 1))
    B[2 * n + 12 :, n : 2 * n] = -D
    B[2 * n + 12 :, 2 * n + 1 :] = np.eye(n)
    return B
