"""The analytic Jacobian (8), its pseudoinverses and the Gramians (11)."""

import numpy as np
import pytest

from mobman import EndogenousKinematics, paper
from mobman import variational as V
from mobman.model import unicycle_with_rtr_arm


@pytest.fixture(scope="module")
def unicycle_kin():
    return EndogenousKinematics(unicycle_with_rtr_arm(), [1.0, -2.0, 0.3],
                                T=1.0, harmonics=3)


def test_jacobian_matches_central_differences(kin, configurations):
    for p in configurations:
        J = kin.jacobian(p)
        Jfd = V.jacobian_fd(kin.output, p, step=1e-6)
        np.testing.assert_allclose(J, Jfd, atol=1e-7)


def test_second_model_jacobian_matches_central_differences(unicycle_kin):
    kin = unicycle_kin
    assert kin.size == 2 * 7 + 3
    rng = np.random.default_rng(5)
    for _ in range(3):
        p = rng.normal(size=kin.size)
        np.testing.assert_allclose(kin.jacobian(p),
                                   V.jacobian_fd(kin.output, p), atol=1e-7)
        np.testing.assert_allclose(kin.extended_jacobian(p),
                                   V.jacobian_fd(kin.extended_output, p),
                                   atol=1e-7)


def test_sensitivity_route_equals_fundamental_matrix_route(kin, configurations):
    for p in configurations:
        np.testing.assert_allclose(kin.jacobian(p),
                                   V.jacobian_fundamental(kin, p), atol=1e-8)


def test_kernel_within_1e8_of_dop853_reference(kin):
    run = paper.run("P", "pinv")
    for p in run.history[kin.names].to_numpy()[::5]:
        ref = V.jacobian_ivp(kin, p, rtol=1e-12, atol=1e-12)
        assert np.abs(kin.jacobian(p) - ref).max() < 1e-8


def test_fundamental_matrix_identity_and_semigroup(kin, configurations):
    p = configurations[1]
    n = kin.robot.platform.n
    np.testing.assert_array_equal(V.fundamental_matrix(kin, p, 0.4, 0.4),
                                  np.eye(n))
    t, s, r = 0.9, 0.55, 0.1
    np.testing.assert_allclose(
        V.fundamental_matrix(kin, p, t, s) @ V.fundamental_matrix(kin, p, s, r),
        V.fundamental_matrix(kin, p, t, r), atol=1e-9)
    # Phi(t, s) Phi(s, t) = I
    np.testing.assert_allclose(
        V.fundamental_matrix(kin, p, t, r) @ V.fundamental_matrix(kin, p, r, t),
        np.eye(n), atol=1e-9)


def test_right_inverse_identities(kin, configurations):
    r = kin.robot.arm.r
    for p in configurations:
        J = kin.jacobian(p)
        np.testing.assert_allclose(J @ kin.pinv(p), np.eye(r), atol=1e-10)   # (13)
        np.testing.assert_allclose(J @ kin.extended_pinv(p), np.eye(r),
                                   atol=1e-10)                               # (23)
        np.testing.assert_allclose(kin.adjoint(p), J.T)                      # (28)


def test_nullspace_projector(kin, configurations):
    for p in configurations:
        J, P = kin.jacobian(p), kin.nullspace_projector(p)
        np.testing.assert_allclose(P @ P, P, atol=1e-10)                     # (14)
        np.testing.assert_allclose(P, P.T, atol=1e-10)
        np.testing.assert_allclose(J @ P, 0.0, atol=1e-10)
        assert np.isclose(np.trace(P), kin.size - kin.robot.arm.r)


def test_pinv_is_the_minimum_norm_solution(kin, configurations):
    p = configurations[2]
    J = kin.jacobian(p)
    eta = np.array([0.3, -1.0, 0.5])
    np.testing.assert_allclose(kin.pinv(p) @ eta,
                               np.linalg.lstsq(J, eta, rcond=None)[0],
                               atol=1e-10)


def test_dexterity_matrix_and_dexterity(kin, configurations):
    for p in configurations:
        J = kin.jacobian(p)
        Dm = kin.dexterity_matrix(p)
        _, C, D = V.mobility_matrix_l2(kin, p)
        np.testing.assert_allclose(Dm, C @ kin.mobility_matrix(p) @ C.T + D @ D.T,
                                   atol=1e-10)                               # (11)
        assert np.isclose(kin.dexterity(p), np.sqrt(np.linalg.det(J @ J.T)))  # (12)


def test_truncated_dexterity_below_l2(kin, configurations):
    for p in configurations:
        M, C, D = V.mobility_matrix_l2(kin, p)
        gap = (C @ M @ C.T + D @ D.T) - kin.dexterity_matrix(p)
        assert np.linalg.eigvalsh(gap).min() > -1e-8
        assert np.linalg.eigvalsh(M - kin.mobility_matrix(p)).min() > -1e-8


def test_truncated_dexterity_grows_with_harmonics(configurations):
    # the truncated spaces are nested, so the Gramians increase
    p2 = configurations[1]
    kins = [paper.kinematics("Q", harmonics=h) for h in (2, 3, 4)]
    lam, x = kins[0].split(p2)
    Ds = []
    for k in kins:
        lam_k = np.zeros((2, k.basis.size))
        lam_k[:, :lam.shape[1]] = lam
        Ds.append(k.dexterity_matrix(k.pack(lam_k, x)))
    for lo, hi in zip(Ds, Ds[1:]):
        assert np.linalg.eigvalsh(hi - lo).min() > -1e-9
