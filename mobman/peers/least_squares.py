"""scipy.optimize.least_squares on the end-point map (3), the first peer.

The motion planning problem (4) is a nonlinear least-squares problem in the
13 coordinates of p, so a user without mobman's algorithms might hand
``K(p) - y_d`` to :func:`scipy.optimize.least_squares`, with our analytic
Jacobian or with finite differences. :func:`mobman.peers.compare` runs
those beside mobman's algorithms and the other peers.

least_squares knows nothing of obstacles: given a ``scene`` it solves the
same problem and only reports the clearance of its solution's motion
(the platform's postures on the RK4 grid by mobman's kernel, measured by
:meth:`mobman.Scene.clearance` along the segments between the nodes).
"""

import time

import numpy as np
from scipy.optimize import least_squares

from .. import paper, variational
from ..errors import check_choice
from ..scene import check_scene

__all__ = ["least_squares_run", "PEERS", "motion_clearance"]

#: least_squares variants: name -> (residual, Jacobian) for a kinematics.
PEERS = {
    "least_squares, analytic J": lambda kin: (kin.output, kin.jacobian),
    "least_squares, finite differences": lambda kin: (kin.output, "2-point"),
    "least_squares, FD over solve_ivp": lambda kin: (
        lambda p: variational.output_ivp(kin, p), "2-point"),
}


def least_squares_run(kin, p0, yd, peer="least_squares, analytic J",
                      tol=paper.TOL, scene=None):
    """One least_squares solve; a row: success, evaluations, time, p.

    ``success`` means ||K(p) - yd|| < tol at the end (scipy's own stopping
    rules, ftol = xtol = gtol = 1e-8, decide when it ends). With a
    `scene` (:class:`mobman.Scene`) the row also has ``clearance`` and
    ``closest``: the minimum signed distance of the solution's motion
    and the obstacle's name (the solve is the same: it cannot avoid
    anything).
    """
    fun, jac = PEERS[check_choice(peer, "peer", PEERS)](kin)
    t0 = time.perf_counter()
    sol = least_squares(lambda p: fun(p) - yd, p0, jac=jac, method="trf")
    seconds = time.perf_counter() - t0
    err = float(np.linalg.norm(fun(sol.x) - yd))
    njev = sol.njev if sol.njev is not None else 0
    # forward differences cost one residual per coordinate per Jacobian
    fd_calls = njev * kin.size if isinstance(jac, str) else 0
    row = {"method": peer, "converged": err < tol, "error_final": err,
           "evaluations": int(sol.nfev + fd_calls), "jacobians": int(njev),
           "seconds": seconds, "norm_p": float(np.linalg.norm(sol.x)),
           "p": sol.x}
    if scene is not None:
        row.update(zip(("clearance", "closest"),
                       motion_clearance(kin, sol.x, scene)))
    return row


def motion_clearance(kin, p, scene):
    """(clearance, closest obstacle's name) of configuration `p`'s motion.

    The platform's postures at the RK4 nodes by mobman's kernel (a
    session of `kin`, so its memo and counters are left alone), measured
    by :meth:`mobman.Scene.clearance` along the segments between them;
    (NaN, "") in a scene without obstacles or for a non-finite `p`.
    """
    check_scene(scene)
    p = np.asarray(p, float)
    if not len(scene) or not np.isfinite(p).all():
        return float("nan"), ""
    q = kin.session().evaluate(p, derivatives=False).q
    c = scene.clearance(q, segments=True)
    return float(c.value), c.name

