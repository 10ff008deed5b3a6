"""Quaternion algebra: products, rotation matrix, attitude Jacobian and 3-parameter maps."""

import casadi as ca
import numpy as np
import pytest

from hybridopt.control import quaternion as qt

pytestmark = pytest.mark.unit

RNG = np.random.default_rng(7)


def random_quat() -> np.ndarray:
    q = RNG.normal(size=4)
    return q / np.linalg.norm(q)


def axis_rotation(axis: np.ndarray, theta: float) -> np.ndarray:
    """Rodrigues' rotation formula, an independent reference for Q(q)."""
    a = axis / np.linalg.norm(axis)
    K = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    return np.eye(3) + np.sin(theta) * K + (1 - np.cos(theta)) * K @ K


def test_products_match_hamilton_rules():
    i, j, k = (np.eye(4)[n] for n in (1, 2, 3))
    assert np.allclose(qt.multiply(i, j), k)
    assert np.allclose(qt.multiply(j, k), i)
    assert np.allclose(qt.multiply(k, i), j)
    assert np.allclose(qt.multiply(j, i), -k)
    q, p = random_quat(), random_quat()
    assert np.allclose(qt.L(q) @ p, qt.R(p) @ q)


def test_unit_norm_preserved_and_inverse():
    q, p = random_quat(), random_quat()
    assert np.linalg.norm(qt.multiply(q, p)) == pytest.approx(1.0, abs=1e-14)
    assert np.allclose(qt.multiply(q, qt.conjugate(q)), [1, 0, 0, 0])
    assert np.allclose(qt.L(q).T @ qt.L(q), np.eye(4))
    assert np.allclose(qt.L(qt.conjugate(q)), qt.L(q).T)


def test_rotation_matrix_against_rodrigues_formula():
    axis, theta = np.array([1.0, -2.0, 0.5]), 1.1
    a = axis / np.linalg.norm(axis)
    q = np.concatenate([[np.cos(theta / 2)], np.sin(theta / 2) * a])
    Q = qt.rotation_matrix(q)
    assert np.allclose(Q, axis_rotation(axis, theta), atol=1e-14)
    assert np.allclose(Q.T @ Q, np.eye(3))
    assert np.linalg.det(Q) == pytest.approx(1.0)
    # Q(q) v equals the vector part of q ∗ [0; v] ∗ q†
    v = np.array([0.3, 0.1, -0.7])
    rotated = qt.multiply(qt.multiply(q, qt.H() @ v), qt.conjugate(q))
    assert np.allclose(Q @ v, rotated[1:])


def test_attitude_jacobian_is_orthonormal_tangent():
    q = random_quat()
    G = qt.attitude_jacobian(q)
    assert np.allclose(G.T @ q, 0, atol=1e-15)
    assert np.allclose(G.T @ G, np.eye(3))
    # first-order: q ∗ rodrigues(φ) = q + G φ + O(|φ|²)
    phi = 1e-5 * np.array([1.0, -0.5, 2.0])
    assert np.allclose(qt.retract(q, phi), q + G @ phi, atol=1e-9)


@pytest.mark.parametrize("kind", qt.MAPS)
def test_maps_are_inverses(kind):
    for _ in range(5):
        q = qt.canonical(random_quat())
        phi = qt.quat_to_params(q, kind)
        assert np.allclose(qt.params_to_quat(phi, kind), q, atol=1e-12)
        assert np.linalg.norm(qt.params_to_quat(phi, kind)) == pytest.approx(1.0)
    phi = np.array([0.2, -0.1, 0.3])
    assert np.allclose(qt.quat_to_params(qt.params_to_quat(phi, kind), kind), phi)


def test_known_values_of_maps():
    theta, axis = np.pi / 3, np.array([0.0, 0.0, 1.0])
    q = np.array([np.cos(theta / 2), 0, 0, np.sin(theta / 2)])
    assert np.allclose(qt.quat_to_axis_angle(q), theta * axis)
    assert np.allclose(qt.quat_to_rodrigues(q), np.tan(theta / 2) * axis)
    assert np.allclose(qt.quat_to_mrp(q), np.tan(theta / 4) * axis)
    assert qt.angle(q) == pytest.approx(theta)


@pytest.mark.parametrize("kind", qt.MAPS)
def test_small_angle_agreement(kind):
    """All maps agree with the rotation vector θa to first order, scaled by 1/(2c)."""
    rotvec = 1e-4 * np.array([0.3, -1.0, 0.5])
    q = qt.axis_angle_to_quat(rotvec)
    c = qt.MAP_SCALE[kind]
    assert np.allclose(qt.quat_to_params(q, kind), rotvec / (2 * c), rtol=1e-7)
    # and the scale is dq/dφ at 0 in units of H
    phi = 1e-6 * np.array([1.0, 2.0, 3.0])
    assert np.allclose(qt.params_to_quat(phi, kind), [1, 0, 0, 0] + c * qt.H() @ phi, atol=1e-11)


def test_attitude_error_and_retract_are_inverse():
    qbar = random_quat()
    phi = np.array([0.1, 0.2, -0.3])
    q = qt.retract(qbar, phi)
    assert np.allclose(qt.attitude_error(q, qbar), phi)
    assert np.allclose(qt.attitude_error(-q, qbar), phi)  # sign-invariant
    assert qt.angle(q, qbar) == pytest.approx(np.linalg.norm(qt.quat_to_axis_angle(q @ qt.L(qbar))))


def test_euler_round_trip():
    rpy = np.array([0.3, -0.2, 2.5])
    q = qt.from_euler(*rpy)
    assert np.allclose(qt.to_euler(q), rpy)
    # 30° roll then the roll axis is body x: Q e_y tilts into +z
    Q = qt.rotation_matrix(qt.from_euler(np.radians(30), 0, 0))
    assert np.allclose(Q @ [0, 1, 0], [0, np.cos(np.radians(30)), np.sin(np.radians(30))])


def test_casadi_forms_match_numpy():
    q_s, w_s, phi_s = ca.SX.sym("q", 4), ca.SX.sym("w", 3), ca.SX.sym("phi", 3)
    fns = ca.Function(
        "f",
        [q_s, w_s, phi_s],
        [qt.rotation_matrix(q_s), qt.attitude_jacobian(q_s), qt.kinematics(q_s, w_s),
         qt.axis_angle_to_quat(phi_s), qt.quat_to_axis_angle(q_s), qt.rodrigues_to_quat(phi_s),
         qt.mrp_to_quat(phi_s), qt.attitude_error(q_s, [0.5, 0.5, 0.5, 0.5])],
    )
    q, w, phi = random_quat(), np.array([0.1, -0.4, 0.2]), np.array([0.3, 0.2, -0.1])
    out = [np.array(o).squeeze() for o in fns(q, w, phi)]
    ref = [qt.rotation_matrix(q), qt.attitude_jacobian(q), qt.kinematics(q, w),
           qt.axis_angle_to_quat(phi), qt.quat_to_axis_angle(q), qt.rodrigues_to_quat(phi),
           qt.mrp_to_quat(phi), qt.attitude_error(q, [0.5, 0.5, 0.5, 0.5])]
    for a, b in zip(out, ref):
        assert np.allclose(a, b, atol=1e-12)
    # the exponential map is smooth at zero: its Jacobian there is H/2
    jac = ca.Function("j", [phi_s], [ca.jacobian(qt.axis_angle_to_quat(phi_s), phi_s)])
    assert np.allclose(np.array(jac([0, 0, 0])), qt.H() / 2)


def test_quaternion_kinematics_preserve_norm():
    """q̇ = ½ G(q) ω is tangent to the unit sphere: qᵀq̇ = 0."""
    q, w = random_quat(), np.array([1.0, -2.0, 0.5])
    assert q @ qt.kinematics(q, w) == pytest.approx(0.0, abs=1e-15)
