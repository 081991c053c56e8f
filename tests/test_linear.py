"""Known answers first: systems whose Phi and Gramians are closed-form."""

import numpy as np
import pytest
from scipy.linalg import expm

from mobman import EndogenousKinematics, MobileManipulator, Platform, TaskMap
from mobman import variational as V

G_CONST = np.array([[1.0, 0.5], [0.0, 2.0], [-1.0, 0.0]])


def const_fields(q, u, c, B, A):
    # q' = G u with constant G: A = 0, Phi = I
    for i in range(3):
        for j in range(2):
            B[i, j] = c[2 * i + j]
        for j in range(3):
            A[i, j] = 0.0


def rot_fields(q, u, c, B, A):
    # q' = u1 N q + u2 e1 with N the rotation generator: A = u1 N
    B[0, 0] = -q[1]
    B[1, 0] = q[0]
    B[0, 1] = 1.0
    B[1, 1] = 0.0
    A[0, 0] = 0.0
    A[0, 1] = -u[0]
    A[1, 0] = u[0]
    A[1, 1] = 0.0


def ident_k(q, x, c, out):
    for i in range(q.size):
        out[i] = q[i]


def ident_k_q(q, x, c, out):
    for i in range(q.size):
        for j in range(q.size):
            out[i, j] = 1.0 if i == j else 0.0


def ident_k_x(q, x, c, out):
    for i in range(out.shape[0]):
        for j in range(out.shape[1]):
            out[i, j] = 0.0


def identity_task(n):
    names = tuple(f"y{i}" for i in range(n))
    return TaskMap("identity", ("x1",), names, ident_k, ident_k_q, ident_k_x)


@pytest.fixture(scope="module")
def constant():
    pl = Platform("constant", ("a", "b", "c"), ("u1", "u2"), const_fields,
                  G_CONST.ravel())
    return EndogenousKinematics(MobileManipulator(pl, identity_task(3)),
                                [0.1, 0.2, 0.3], T=2.0, harmonics=3, steps=50)


@pytest.fixture(scope="module")
def rotating():
    pl = Platform("rotating", ("a", "b"), ("u1", "u2"), rot_fields)
    return EndogenousKinematics(MobileManipulator(pl, identity_task(2)),
                                [1.0, 0.5], T=1.5, harmonics=2, steps=300)


def test_constant_platform_gramians(constant):
    kin = constant
    p = np.random.default_rng(0).normal(size=kin.size)
    T = kin.T
    # M = integral of G G^T = T G G^T, on L² and (as only the constant
    # basis function has a nonzero mean) on the truncated space too
    M, C, D = V.mobility_matrix_l2(kin, p)
    np.testing.assert_allclose(M, T * G_CONST @ G_CONST.T, atol=1e-10)
    np.testing.assert_allclose(kin.mobility_matrix(p), T * G_CONST @ G_CONST.T,
                               atol=1e-10)
    np.testing.assert_allclose(V.fundamental_matrix(kin, p, 1.7, 0.2),
                               np.eye(3), atol=1e-12)
    # q(T) = q0 + G integral u = q0 + sqrt(T) G lam[:, 0]
    lam, _ = kin.split(p)
    np.testing.assert_allclose(kin.output(p),
                               kin.q0 + np.sqrt(T) * G_CONST @ lam[:, 0],
                               atol=1e-12)


def test_rotating_platform_fundamental_matrix(rotating):
    kin = rotating
    a = 0.7  # u1 = a constant: lam[0, 0] = a sqrt(T)
    lam = np.zeros((2, kin.basis.size))
    lam[0, 0] = a * np.sqrt(kin.T)
    lam[1, 1:] = [0.3, -0.2, 0.1, 0.4]
    p = kin.pack(lam, [0.0])
    N = np.array([[0.0, -1.0], [1.0, 0.0]])
    for t, s in [(1.2, 0.3), (0.4, 1.1), (1.5, 0.0)]:
        np.testing.assert_allclose(V.fundamental_matrix(kin, p, t, s),
                                   expm(a * N * (t - s)), atol=1e-9)


def test_rotating_platform_jacobian_matches_integral(rotating):
    # with Phi known, (8) is a plain quadrature we can do by hand
    kin = rotating
    lam = np.zeros((2, kin.basis.size))
    a = 0.7
    lam[0, 0] = a * np.sqrt(kin.T)
    lam[1, :] = [0.2, 0.3, -0.2, 0.1, 0.4]
    p = kin.pack(lam, [0.0])
    N = np.array([[0.0, -1.0], [1.0, 0.0]])
    s, w = np.polynomial.legendre.leggauss(40)
    s, w = 0.5 * kin.T * (s + 1), 0.5 * kin.T * w
    traj = V.reference_trajectory(kin, p).sol(s).T
    cols = np.zeros((2, 2, kin.basis.size))
    for sk, wk, qk in zip(s, w, traj):
        B = np.array([[-qk[1], 1.0], [qk[0], 0.0]])
        cols += wk * np.einsum("ai,j->aij", expm(a * N * (kin.T - sk)) @ B,
                               kin.basis(sk))
    J = kin.jacobian(p)
    np.testing.assert_allclose(J[:, :-1], cols.reshape(2, -1), atol=1e-8)
