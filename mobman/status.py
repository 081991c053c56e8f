"""How a run ended: the one table of statuses, an ``enum.IntEnum``.

A :class:`Status` is an integer (``Status.STALLED == 3``), so tables keep
storing plain integers and old comparisons keep working; readers compare
with the members (``table.status == Status.STALLED``). Each member
carries the start of its run's message (:attr:`Status.message`).

``COLLIDES`` is the status of a run in a scene that reaches the goal
(||e|| < tol) along a motion whose footprint overlaps an obstacle
(clearance < 0): the task is solved, the motion is not collision-free,
so it is not a success. Without a scene no run has it.
"""

from enum import IntEnum

__all__ = ["Status", "MESSAGES"]


class Status(IntEnum):
    """The status of a :class:`mobman.PlanResult` (its ``status``)."""

    CONVERGED = 0
    THETA_MAX = 1
    SINGULAR = 2
    STALLED = 3
    NON_FINITE = 4
    UNSTABLE = 5
    MAX_STEPS = 6
    MAX_EVALUATIONS = 7
    STEP_FLOOR = 8
    COLLIDES = 9

    @property
    def message(self):
        """What the status means: the start of the run's message."""
        return _MESSAGES[self]



_MESSAGES = {
    Status.CONVERGED: "converged: ||e|| < tol",
    Status.THETA_MAX: "theta_max reached before ||e|| < tol",
    Status.SINGULAR: "met a singular configuration",
    Status.STALLED: "stalled: ||e|| stopped decreasing",
    Status.NON_FINITE: "non-finite value",
    Status.UNSTABLE: "unstable: the fixed step is past its stability limit",
    Status.MAX_STEPS: "max_steps reached before ||e|| < tol",
    Status.MAX_EVALUATIONS: "max_evaluations reached before ||e|| < tol",
    Status.STEP_FLOOR: "step size below its floor",
    Status.COLLIDES: ("reached ||e|| < tol, but the motion passes through "
                      "an obstacle"),
}

#: Status -> the start of its message (a plain dict, for old readers).
MESSAGES = {s: s.message for s in Status}
