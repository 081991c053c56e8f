"""What a user would pick instead: least_squares, CasADi/IPOPT and OMPL.

=================  ======================================================
module             peer
=================  ======================================================
``least_squares``  :func:`scipy.optimize.least_squares` on K(p) - y_d, (3)
``casadi``         IPOPT on (4) in the coefficients of (2), and direct
                   multiple shooting (piecewise-constant controls); any
                   robot through a casadi.Callback on mobman's K and J
``ompl``           ``ompl.control`` kinodynamic planners (a related
                   problem: piecewise-constant controls, free final time)
``side_by_side``   :func:`compare` and :func:`summary`, one process
``grids``          CasADi and OMPL over grids of starts, cached (in a
                   scene too)
``scenes``         every method on one scene of obstacles (clearance
                   constraints, a validity checker), re-checked by
                   mobman's kernel
=================  ======================================================

casadi and ompl are optional (``pip install mobman[peers]``); without
them :func:`compare` warns which is missing and skips their rows.
"""

from ._available import INSTALL
from .least_squares import PEERS, least_squares_run
from .side_by_side import (CASADI, CASADI_CALLBACK, COLUMNS, OMPL,
                           PeerUnavailableWarning,
                           compare, compare_cached, energy_and_length, summary)

__all__ = ["PEERS", "CASADI", "CASADI_CALLBACK", "OMPL", "COLUMNS", "INSTALL",
           "compare", "summary", "compare_cached", "least_squares_run", "energy_and_length",
           "PeerUnavailableWarning"]
