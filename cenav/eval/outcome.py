"""Outcome: how an evaluation episode ended (paper "Evaluation Metrics")."""

from __future__ import annotations

from enum import IntEnum

__all__ = ["Outcome"]


class Outcome(IntEnum):
    """Terminal state of one episode; stored as int8 in batched tensors.

    RUNNING: not finished yet (only seen while the episode loop runs).
    SUCCESS: the centre came within the goal tolerance (0.3 m) with no collision before.
    COLLISION: the body overlapped an obstacle (checked before success in the same step).
    TIMEOUT: the episode time limit ran out (`cenav.eval.time_limit`).
    """

    RUNNING = 0
    SUCCESS = 1
    COLLISION = 2
    TIMEOUT = 3

    @property
    def label(self) -> str:
        """Lower-case name used in reports ("success", "collision", "timeout")."""
        return self.name.lower()
