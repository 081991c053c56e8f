"""Truncated Fourier controls: the coordinates of L²_m[0, T], eq. (2)."""

import numpy as np

from .errors import check_positive, check_vector

__all__ = ["FourierBasis"]


class FourierBasis:
    """Orthonormal trigonometric basis of L²[0, T] up to `harmonics`.

    The functions are, in this order,

        1/sqrt(T),  sqrt(2/T) sin(2 pi k t/T),  sqrt(2/T) cos(2 pi k t/T)

    for k = 1 .. `harmonics`. With T = 1 and two harmonics these are the
    paper's five functions (Section 4). Because they are orthonormal, the
    inner product (2) restricted to their span is the Euclidean product of
    coefficient vectors.

    Parameters
    ----------
    T : float
        Control horizon, > 0.
    harmonics : int
        Number of harmonics, >= 0.
    """

    def __init__(self, T=1.0, harmonics=2):
        self.T = check_positive(T, "T")
        self.harmonics = int(check_positive(harmonics, "harmonics",
                                            strict=False, integer=True))

    @property
    def size(self):
        """Number of basis functions per control input."""
        return 2 * self.harmonics + 1

    def __repr__(self):
        return f"FourierBasis(T={self.T:g}, harmonics={self.harmonics})"

    def __call__(self, t):
        """Basis values at times `t`: shape ``t.shape + (size,)``."""
        t = np.asarray(t, dtype=float)
        w = 2.0 * np.pi * t[..., None] * np.arange(1, self.harmonics + 1) / self.T
        out = np.empty(t.shape + (self.size,))
        out[..., 0] = 1.0 / np.sqrt(self.T)
        out[..., 1::2] = np.sqrt(2.0 / self.T) * np.sin(w)
        out[..., 2::2] = np.sqrt(2.0 / self.T) * np.cos(w)
        return out

    def names(self, control):
        """Coefficient names for one control input, e.g. ``u1[0]``…``u1[4]``."""
        return [f"{control}[{j}]" for j in range(self.size)]

    def control(self, coefficients, t):
        """Control values u(t) from an (m, size) coefficient array.

        Returns an array of shape ``t.shape + (m,)``.
        """
        lam = check_vector(coefficients, "coefficients", ndim=2)
        if lam.shape[1] != self.size:
            raise ValueError(f"coefficients must have {self.size} columns "
                             f"(one per basis function), got {lam.shape[1]}")
        return self(t) @ lam.T

    def project(self, fn, m, nodes=64):
        """Coefficients (m, size) of the L² projection of u = fn(t).

        `fn` maps an array of times to an array of shape (len(t), m). Gauss-
        Legendre quadrature on `nodes` points per harmonic period is used.
        """
        x, w = np.polynomial.legendre.leggauss(nodes)
        panels = max(1, self.harmonics)
        edges = np.linspace(0.0, self.T, panels + 1)
        t = (0.5 * (edges[1:] - edges[:-1])[:, None] * (x + 1) + edges[:-1, None]).ravel()
        wt = (0.5 * (edges[1:] - edges[:-1])[:, None] * w).ravel()
        u = np.asarray(fn(t), dtype=float).reshape(t.size, m)
        return u.T @ (self(t) * wt[:, None])  # (m, size)

    def samples(self, steps):
        """Basis at the RK4 nodes t_k and t_k + h/2, shape (2*steps + 1, size)."""
        return self(np.linspace(0.0, self.T, 2 * steps + 1))
