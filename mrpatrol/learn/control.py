"""The robot "brain" of the learning environments: SUNS's agent with the network removed.

:class:`ExternalControl` keeps exactly the belief, intention bookkeeping, messages and
input features of the SUNS/MNS agent (:class:`~mrpatrol.strategies.neural.NeuralStrategy`,
Ward, McConville, Hunt, arXiv:2412.11916), but its ``on_arrival`` returns
:data:`~mrpatrol.strategies.base.DECISION_PENDING`: the environment reads the robot's
observation and supplies the decision. So a policy trained here sees the very inputs it
will get inside ``mrpatrol.simulate(strategy="suns")``.
"""

from __future__ import annotations

import numpy as np

from mrpatrol.strategies.base import DECISION_PENDING, Message
from mrpatrol.strategies.intentions import INTENT
from mrpatrol.strategies.neural import NeuralStrategy


class ExternalControl(NeuralStrategy):
    """One robot whose decisions come from outside (a policy), via ``Engine.resume``."""

    name = "external"
    model_name = None

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self.vertex = -1
        self.time = 0.0
        self.inv_imax = 1.0

    def on_arrival(self, vertex: int, t: float):
        if self.inbox:
            self._always_long = False  # a lone robot heard another (one joined): announce
            self.read_inbox()
        self.belief.visit(vertex, t)
        if self._norm_current:
            self.inv_delta = 1.0 / self.graph.paths.eccentricity(vertex)
        imax = t - self.belief.oldest_visit()
        self.inv_imax = 1.0 / imax if imax > 0 else 1.0
        self.vertex, self.time = vertex, t
        return DECISION_PENDING, []

    def observation(self) -> np.ndarray:
        """The SUN's (N, 2) input ``[I/I_max, D(c,·)/δ]`` at the current decision."""
        return self.features(self.vertex, self.time, self.inv_imax)

    def intents(self) -> np.ndarray:
        """How many other robots announced each vertex as their next goal."""
        return np.asarray(self.n_intent, dtype=np.float32)

    def decide(self, target: int) -> tuple[int, list[Message]]:
        """Action "vertex ``target``": one edge along the shortest path towards it.

        Returns the engine goal (that neighbour, or the current vertex to wait a
        moment — also when ``target`` cannot be reached in the robot's map of an
        open-world run) and the intent broadcast SUNS would send.
        """
        c = self.vertex
        nxt = c if target == c else self.graph.paths.next_hop(c, target)
        if nxt < 0:  # unreachable in this robot's map (an edge closed): wait a moment
            nxt = c
        if self._always_long:  # a team of one (no robot heard yet): nobody to tell
            return nxt, []
        return nxt, [Message(self.agent_id, INTENT, (c, nxt))]
