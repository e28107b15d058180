"""The wireless link between host and robot: latency, jitter and loss.

One :class:`LinkQueue` per direction. Times are simulated seconds. A packet
sent at ``t`` is lost with probability ``loss``; otherwise it is delivered at
``t + latency + U(0, jitter)``. Jitter can reorder packets (the robot counts
a command overtaken by a newer one as a late packet and drops it).
"""

from __future__ import annotations

import heapq
from typing import Any

import numpy as np

from .sim_config import LinkDirection


class LinkQueue:
    def __init__(self, cfg: LinkDirection, rng: np.random.Generator):
        self.cfg, self.rng = cfg, rng
        self._heap: list[tuple[float, int, Any]] = []
        self._count = 0
        self.sent = 0
        self.lost = 0

    def send(self, item: Any, t: float) -> bool:
        """Put ``item`` on the link at time ``t``; False if the link loses it."""
        self.sent += 1
        c = self.cfg
        if c.loss and self.rng.random() < c.loss:
            self.lost += 1
            return False
        delay = c.latency + (self.rng.uniform(0.0, c.jitter) if c.jitter else 0.0)
        heapq.heappush(self._heap, (t + delay, self._count, item))
        self._count += 1
        return True

    def due(self, t: float) -> list[Any] | tuple:
        """Items delivered at or before ``t``, in delivery order."""
        heap = self._heap
        if not heap or heap[0][0] > t + 1e-9:
            return ()  # the common case, without building a list
        out = []
        while heap and heap[0][0] <= t + 1e-9:
            out.append(heapq.heappop(heap)[2])
        return out

    def next_delivery(self) -> float | None:
        return self._heap[0][0] if self._heap else None

    def __len__(self) -> int:
        return len(self._heap)
