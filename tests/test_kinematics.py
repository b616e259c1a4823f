"""The compiled chain kinematics (``workbench.model.kinematics``) give pinocchio's placements and Jacobians, its point
Jacobian matches central finite differences, and its IK attempt is the loop ``ik.solve_ik`` documents."""

import numpy as np
import pinocchio as pin
import pytest

from workbench.model import _kinematics_kernel as K
from workbench.model.kinematics import ChainKinematics, FrameIK
from workbench.model.robot import load_robot


@pytest.mark.parametrize("name", ["panda", "ur5", "kinova"])
def test_placements_and_world_jacobian_match_pinocchio(name):
    robot = load_robot(name)
    model, data = robot.model, robot.model.createData()
    chain = ChainKinematics.from_model(model)
    assert chain is not None
    rng = np.random.default_rng(3)
    for _ in range(30):
        _assert_matches_pinocchio(chain, model, data, rng.uniform(robot.q_lower, robot.q_upper))


def _assert_matches_pinocchio(chain, model, data, q):
    """The chain's placements and world Jacobian at ``q`` are pinocchio's ``oMi`` and ``data.J``."""
    pin.computeJointJacobians(model, data, q)
    H = chain.placements(q)
    for j in range(1, model.njoints):
        np.testing.assert_allclose(H[j], data.oMi[j].homogeneous, atol=1e-12)
    np.testing.assert_allclose(chain.world_jacobian(H), data.J, atol=1e-12)


def test_point_jacobian_matches_finite_differences(panda):
    chain = ChainKinematics.from_model(panda.model)
    rng = np.random.default_rng(4)
    j = panda.model.njoints - 1
    local = np.array([0.03, -0.02, 0.11, 1.0])  # a point fixed on the last body, homogeneous, m
    eps = 1e-6
    for _ in range(10):
        q = rng.uniform(panda.q_lower, panda.q_upper)
        H = chain.placements(q)
        p = H[j] @ local
        J = K.point_jacobian(chain.world_jacobian(H), chain.support_mask[j], p[:3])
        fd = np.zeros((3, panda.model.nv))
        for c in range(panda.model.nv):
            dq = np.zeros(panda.model.nv)
            dq[c] = eps
            fd[:, c] = ((chain.placements(q + dq)[j] @ local) - (chain.placements(q - dq)[j] @ local))[:3] / (2 * eps)
        np.testing.assert_allclose(J[:3], fd, atol=1e-7)


def test_a_model_with_a_multi_dof_joint_is_not_a_chain():
    model = pin.Model()
    model.addJoint(0, pin.JointModelSpherical(), pin.SE3.Identity(), "ball")
    assert ChainKinematics.from_model(model) is None


def test_frame_ik_reaches_a_reachable_target_and_reports_an_unreachable_one(panda):
    ik = FrameIK.from_model(panda.model, panda.ee_frame_id)
    q0 = panda.neutral()
    data = panda.model.createData()
    pin.framesForwardKinematics(panda.model, data, q0)
    np.testing.assert_allclose(ik.position(q0), data.oMf[panda.ee_frame_id].translation, atol=1e-12)
    kw = dict(damping=1e-3, posture_weight=0.3, step_limit_rad=0.5, tol_m=1e-3, max_iterations=25,
              stall_ratio=0.98, stall_iterations=3)
    target = ik.position(q0) + np.array([0.05, -0.04, 0.03])
    q, err, iterations, ok = ik.solve(q0, target, q0, panda.q_lower, panda.q_upper, **kw)
    assert ok and err < 1e-3 and 0 < iterations < 25
    assert np.linalg.norm(ik.position(q) - target) == pytest.approx(err)
    assert np.all(q >= panda.q_lower) and np.all(q <= panda.q_upper)
    far = ik.position(q0) + np.array([3.0, 0.0, 0.0])  # 3 m away: out of the arm's reach
    q, err, iterations, ok = ik.solve(q0, far, q0, panda.q_lower, panda.q_upper, **kw)
    assert not ok and err > 1.0 and iterations <= 25
    assert np.linalg.norm(ik.position(q) - far) == pytest.approx(err)


def test_prismatic_and_unaligned_joints_match_pinocchio():
    """A made-up chain with every joint kind ``ChainKinematics`` takes: RX, PY, revolute and prismatic about
    unaligned axes, against pinocchio's placements and world Jacobian."""
    model = pin.Model()
    rng = np.random.default_rng(7)

    def placement():
        return pin.SE3(pin.exp3(rng.normal(size=3)), rng.uniform(-0.3, 0.3, 3))

    parent = 0
    for k, jm in enumerate([pin.JointModelRX(), pin.JointModelPY(),
                            pin.JointModelRevoluteUnaligned(*(np.array([1.0, 2.0, -0.5]) / np.linalg.norm([1, 2, -0.5]))),
                            pin.JointModelPrismaticUnaligned(*(np.array([0.3, -1.0, 0.4]) / np.linalg.norm([0.3, -1, 0.4]))),
                            pin.JointModelRZ()]):
        parent = model.addJoint(parent, jm, placement(), f"j{k}")
    data = model.createData()
    chain = ChainKinematics.from_model(model)
    assert chain is not None and list(chain.kind) == [0, K.REVOLUTE, K.PRISMATIC, K.REVOLUTE, K.PRISMATIC, K.REVOLUTE]
    for _ in range(20):
        _assert_matches_pinocchio(chain, model, data, rng.uniform(-1.5, 1.5, model.nq))


def test_read_only_configurations_are_accepted(panda):
    """A snapshot's q is read-only; the compiled kernels take writable arrays, the wrappers copy."""
    ik = FrameIK.from_model(panda.model, panda.ee_frame_id)
    q = panda.neutral().copy()
    q.flags.writeable = False
    np.testing.assert_allclose(ik.chain.placements(q), ik.chain.placements(q.copy()))
    np.testing.assert_allclose(ik.position(q), ik.position(q.copy()))
