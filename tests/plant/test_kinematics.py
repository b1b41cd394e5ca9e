import numpy as np
import pytest

from hpm.plant.errors import KinematicsError
from hpm.plant.kinematics import angular_velocity, forward_kinematics, inverse_kinematics, jacobian, length_accelerations, length_rates, mechanism, rotation, workspace_margins
from hpm.plant.parameters import Rig
from hpm.systems.trajectories import PaperTrajectory


def test_level_platform_lengths_equal_height(rig):
    for z in (0.5, 0.6, 0.75, 0.9):
        np.testing.assert_allclose(inverse_kinematics([z, 0.0, 0.0], rig), [z] * 3,
                                   rtol=0, atol=1e-15)


def test_rotation_matches_eq5_product(rig):
    a, b = 0.3, -0.7
    rx = np.array([[1, 0, 0], [0, np.cos(a), -np.sin(a)], [0, np.sin(a), np.cos(a)]])
    ry = np.array([[np.cos(b), 0, np.sin(b)], [0, 1, 0], [-np.sin(b), 0, np.cos(b)]])
    np.testing.assert_allclose(rotation(a, b), ry @ rx, atol=1e-15)


def test_angular_velocity_is_exact_not_paper_approximation():
    # omega^ = R_dot R^T, from finite differences of the rotation.
    q = np.array([0.6, 0.2, 0.5])
    q_dot = np.array([0.0, 0.7, -0.4])
    h = 1e-6
    r_dot = (rotation(*(q + h * q_dot)[1:]) - rotation(*(q - h * q_dot)[1:])) / (2 * h)
    w_hat = r_dot @ rotation(*q[1:]).T
    omega_fd = np.array([w_hat[2, 1], w_hat[0, 2], w_hat[1, 0]])
    np.testing.assert_allclose(angular_velocity(q, q_dot, Rig()), omega_fd, atol=1e-8)
    assert abs(omega_fd[2]) > 0.1  # the paper's omega_z = 0 would be wrong here


def test_jacobian_matches_central_differences(rig, workspace_poses):
    q = workspace_poses
    assert len(q) >= 1000
    h = 1e-6
    fd = np.stack([(inverse_kinematics(q + h * e, rig) - inverse_kinematics(q - h * e, rig))
                   / (2 * h) for e in np.eye(3)], axis=-1)
    jac = jacobian(q, rig)
    scale = np.max(np.abs(jac), axis=(-2, -1), keepdims=True)
    assert np.max(np.abs(jac - fd) / scale) < 1e-6


def test_length_rates_equal_jacobian_times_speed(rig, workspace_poses):
    rng = np.random.default_rng(1)
    q_dot = rng.normal(size=workspace_poses.shape)
    np.testing.assert_allclose(length_rates(workspace_poses, q_dot, rig),
                               np.einsum("nij,nj->ni", jacobian(workspace_poses, rig), q_dot),
                               atol=1e-12)


@pytest.mark.parametrize("number", [1, 2])
def test_length_accelerations_match_differences_of_rates(rig, number):
    traj = PaperTrajectory(number)
    t = np.linspace(0.1, 9.9, 200)
    h = 1e-5

    def rates(time):
        q, qd, _ = traj.evaluate(time)
        return length_rates(q, qd, rig)

    fd = (rates(t + h) - rates(t - h)) / (2 * h)
    q, qd, qdd = traj.evaluate(t)
    l_ddot = length_accelerations(q, qd, qdd, rig)
    assert np.max(np.abs(l_ddot - fd)) < 1e-6 * max(1.0, np.max(np.abs(l_ddot)))


def test_forward_kinematics_inverts_inverse(rig, workspace_poses):
    worst = 0.0
    for q in workspace_poses:
        q_back = forward_kinematics(inverse_kinematics(q, rig), rig)
        worst = max(worst, np.max(np.abs(q_back - q)))
    assert worst < 1e-9


def test_forward_kinematics_from_previous_solution(rig):
    traj = PaperTrajectory(2)
    q_prev = None
    for t in np.linspace(0, 2, 201):
        q, _, _ = traj.evaluate(t)
        q_prev = forward_kinematics(inverse_kinematics(q, rig), rig, q_guess=q_prev)
        np.testing.assert_allclose(q_prev, q, atol=1e-9)


def test_unreachable_lengths_raise_naming_lengths_and_residual(rig):
    with pytest.raises(KinematicsError, match=r"lengths \[0\.5, 0\.5, 1\.5\].*residual"):
        forward_kinematics([0.5, 0.5, 1.5], rig)


def test_workspace_margins(rig):
    m = workspace_margins(np.array([[0.6, 0.0, 0.0], [0.95, 0.0, 0.0]]), rig)
    np.testing.assert_allclose(m["stroke_low"], [[0.1] * 3, [0.45] * 3], atol=1e-12)
    np.testing.assert_allclose(m["stroke_high"], [[0.3] * 3, [-0.05] * 3], atol=1e-12)
    # Level platform: J = [[1, r sin th_i, -r cos th_i]]; its determinant by hand.
    th = np.asarray(rig.geometry.joint_angles_rad)
    r = rig.geometry.radius_m
    hand = np.linalg.det(np.stack([np.ones(3), r * np.sin(th), -r * np.cos(th)], axis=-1))
    np.testing.assert_allclose(m["det_jacobian"], [hand, hand], rtol=1e-12)
    assert abs(hand) > rig.geometry.min_abs_det_jacobian


def test_one_pose_kernel_matches_the_vectorised_kinematics(rig, workspace_poses):
    # Forward kinematics runs on a float kernel; it must be the same IK and
    # Jacobian as the broadcasting functions, to rounding.
    from hpm.plant.kinematics import _lengths_and_jacobian, _solve3

    for q in workspace_poses:
        lengths, jac = _lengths_and_jacobian(q, mechanism(rig))
        np.testing.assert_allclose(lengths, inverse_kinematics(q, rig), rtol=1e-14, atol=0)
        np.testing.assert_allclose(jac, jacobian(q, rig), rtol=0, atol=1e-14)
        b = np.array([0.3, -1.2, 0.7])
        np.testing.assert_allclose(_solve3(jac, b), np.linalg.solve(jac, b), rtol=1e-12)
    assert _solve3([[1.0, 2.0, 3.0], [2.0, 4.0, 6.0], [0.0, 0.0, 1.0]], [1.0, 2.0, 3.0]) is None
