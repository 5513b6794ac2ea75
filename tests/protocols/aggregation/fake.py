"""The kernel's FakeContext with helpers for the aggregation handshake tests."""

from __future__ import annotations

from typing import Any

import numpy as np

from swarm_des.config import SwarmConfig
from swarm_des.testing import FakeContext
from swarm_des.world import Neighbour


class FakeCtx(FakeContext):
    """FakeContext with scripted placement of neighbours and typed message picking."""

    def __init__(self, robot_id: int, robots: int = 10, now: float = 0.0) -> None:
        super().__init__(
            id=robot_id,
            now=now,
            config=SwarmConfig(robots=robots),
            rng=np.random.default_rng(robot_id),
        )

    def place(self, other: int, dx: float, dy: float) -> None:
        """Sense robot ``other`` at ``(dx, dy)`` from now on."""
        placed = {n.id: n for n in self.neighbours}
        placed[other] = Neighbour(other, dx, dy, float(np.hypot(dx, dy)))
        self.neighbours = tuple(placed[j] for j in sorted(placed))

    def take(self, kind: type) -> list[tuple[int | None, Any]]:
        """Sent messages of one type, unicasts as (to, msg) and broadcasts as (None, msg);
        then forget everything sent."""
        out: list[tuple[int | None, Any]] = [(to, m) for to, m in self.sent if isinstance(m, kind)]
        out += [(None, m) for m in self.broadcasts if isinstance(m, kind)]
        self.clear()
        return out
