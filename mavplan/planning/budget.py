"""Work limits every planning stage honours: a deadline on an injected clock, size caps.

``planner.timeout`` (``docs/scenario-format.md``) bounds the whole search, refinement and
smoothing, so every stage takes a :class:`Deadline` and checks it inside its inner loops;
tests pass a fake clock instead of sleeping. Work that would grow with an unchecked ratio
(scene size / step, curve length / tolerance) is capped by the limits below and refused with
a :class:`ValueError` that names the largest accepted value, before anything is allocated.
"""

from __future__ import annotations

import time
from collections.abc import Callable

from mavplan.errors import PlanningError

__all__ = [
    "MAX_ASTAR_WAYPOINTS",
    "MAX_CHORDS_PER_PIECE",
    "MAX_CONNECT_NODES",
    "MAX_STEPS_PER_SCENE",
    "MAX_TREE_NODES",
    "Deadline",
    "PlanningTimeout",
]

#: Largest ratio of the flight volume's diagonal to the RRT step (a CONNECT across the volume
#: then takes at most this many steps; it is decided by bisection, not step by step).
MAX_STEPS_PER_SCENE = 1_000_000
#: Most nodes one CONNECT adds to a tree; a longer free run adds evenly spaced nodes.
MAX_CONNECT_NODES = 1024
#: Most nodes of one RRT tree (24 bytes each); the search stops with ``NODE_LIMIT`` there.
MAX_TREE_NODES = 1 << 20
#: Most waypoints the improved A* takes (its visibility table is quadratic in them).
MAX_ASTAR_WAYPOINTS = 2048
#: Most chords one Bezier piece is cut into for a clearance test or for leg sampling.
MAX_CHORDS_PER_PIECE = 200_000


class PlanningTimeout(PlanningError):
    """``planner.timeout`` passed inside a stage (exit status 3, like any planning failure;
    ``reason`` ``timeout``)."""

    def __init__(self, message: str, *, obstacle: str | None = None):
        super().__init__(message, reason="timeout", obstacle=obstacle)


class Deadline:
    """An absolute time on a clock after which work stops.

    Args:
        at: a ``clock()`` value, or None for no deadline.
        clock: returns seconds (monotonic); injected so tests need not sleep.

    >>> Deadline(None).passed()
    False
    >>> Deadline(5.0, clock=lambda: 6.0).passed()
    True
    """

    __slots__ = ("at", "clock")

    def __init__(self, at: float | None, clock: Callable[[], float] = time.monotonic):
        self.at = at
        self.clock = clock

    def passed(self) -> bool:
        """Whether the deadline has passed (never, without one)."""
        return self.at is not None and self.clock() >= self.at

    def check(self, stage: str) -> None:
        """Raise :class:`PlanningTimeout` naming ``stage`` when the deadline has passed."""
        if self.passed():
            raise PlanningTimeout(
                f"{stage}: planner.timeout passed before it finished (nothing was written)"
            )


#: No deadline.
NO_DEADLINE = Deadline(None)
