"""The "hand": a person holding a joint's link, as in the paper's Fig. 4b–c (the test rig's
experiments; a plant option on any robot, ``PlantConfig.hand``).

A spring-damper from the link to a held position, on during each ``HandPhase``
(``start_s <= t < end_s``, simulated time) and off otherwise::

    τ_hand = -k_h (q - q_hold) - d_h q̇        (N·m on the link joint)

``q_hold`` is the phase's ``hold_position_rad``, or, when that is ``None``, the link angle at the
instant the hand closes (the first physics substep of the phase), kept for the whole phase.
Phases are sorted and do not overlap (``plant.config.HandConfig`` checks it).
"""

from __future__ import annotations

from collections.abc import Sequence

from bus.clock import NS_PER_S
from plant.config import HandPhase


class Hand:
    """Switches the phases of a scripted hand on simulated time and gives its torque."""

    def __init__(self, phases: Sequence[HandPhase]) -> None:
        self.phases = tuple(phases)
        self._windows = [
            (round(p.start_s * NS_PER_S), round(p.end_s * NS_PER_S), p) for p in self.phases
        ]
        self.reset()

    def reset(self) -> None:
        self._next = 0  # index of the first phase not yet finished
        self._closed = -1  # index of the phase the hand is closed in, or -1
        self.active = False
        self.hold_position_rad: float | None = None
        self.torque_nm = 0.0

    def torque(self, t_ns: int, q: float, q_dot: float) -> float:
        """Hand torque on the link for a substep starting at ``t_ns`` (times non-decreasing)."""
        windows = self._windows
        n, nxt = len(windows), self._next
        while nxt < n and t_ns >= windows[nxt][1]:
            nxt += 1  # phase over: open the hand
        self._next = nxt
        if nxt < n and t_ns >= windows[nxt][0]:
            phase = windows[nxt][2]
            if self._closed != nxt:
                self._closed = nxt
                hold = phase.hold_position_rad
                self.hold_position_rad = q if hold is None else hold
            assert self.hold_position_rad is not None
            self.active = True
            self.torque_nm = (
                -phase.stiffness_nm_rad * (q - self.hold_position_rad)
                - phase.damping_nm_s_rad * q_dot
            )
        else:
            self.active = False
            self.hold_position_rad = None
            self.torque_nm = 0.0
        return self.torque_nm
