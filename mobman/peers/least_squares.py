"""scipy.optimize.least_squares on the end-point map (3), the first peer.

The motion planning problem (4) is a nonlinear least-squares problem in the
13 coordinates of p, so a user without mobman's algorithms might hand
``K(p) - y_d`` to :func:`scipy.optimize.least_squares`, with our analytic
Jacobian or with finite differences. :func:`mobman.peers.compare` runs
those beside mobman's algorithms and the other peers.
"""

import time

import numpy as np
import pandas as pd
from scipy.optimize import least_squares

from .. import paper, variational
from ..errors import check_choice

__all__ = ["least_squares_run", "PEERS"]

#: least_squares variants: name -> (residual, Jacobian) for a kinematics.
PEERS = {
    "least_squares, analytic J": lambda kin: (kin.output, kin.jacobian),
    "least_squares, finite differences": lambda kin: (kin.output, "2-point"),
    "least_squares, FD over solve_ivp": lambda kin: (
        lambda p: variational.output_ivp(kin, p), "2-point"),
}


def least_squares_run(kin, p0, yd, peer="least_squares, analytic J",
                      tol=paper.TOL):
    """One least_squares solve; a row: success, evaluations, time, p.

    ``success`` means ||K(p) - yd|| < tol at the end (scipy's own stopping
    rules, ftol = xtol = gtol = 1e-8, decide when it ends).
    """
    fun, jac = PEERS[check_choice(peer, "peer", PEERS)](kin)
    t0 = time.perf_counter()
    sol = least_squares(lambda p: fun(p) - yd, p0, jac=jac, method="trf")
    seconds = time.perf_counter() - t0
    err = float(np.linalg.norm(fun(sol.x) - yd))
    njev = sol.njev if sol.njev is not None else 0
    # forward differences cost one residual per coordinate per Jacobian
    fd_calls = njev * kin.size if isinstance(jac, str) else 0
    return {"method": peer, "converged": err < tol, "error_final": err,
            "evaluations": int(sol.nfev + fd_calls), "jacobians": int(njev),
            "seconds": seconds, "norm_p": float(np.linalg.norm(sol.x)),
            "p": sol.x}

