"""Intention bookkeeping: the intent-only fast loop equals the general one, and expiry
clears a silent sender's slot (mrpatrol.strategies.intentions)."""

from __future__ import annotations

import math

from hypothesis import given, settings
from hypothesis import strategies as st

from mrpatrol.graph.generators import grid
from mrpatrol.strategies.base import IdlenessBelief, Message
from mrpatrol.strategies.intentions import (
    FAIL,
    INTENT,
    IntentExpiry,
    apply_arrival_messages,
    apply_intent_messages,
)

GRAPH = grid(3, 3)
N_TEAM = 3


def _box(draw_msgs: list[tuple[int, int, int, float, bool]]) -> list[tuple[Message, float]]:
    box, t = [], 0.0
    for sender, reached, nxt, dt, fail in draw_msgs:
        t += dt
        msg = Message(sender, FAIL, {"t": t}) if fail else Message(sender, INTENT, (reached, nxt))
        box.append((msg, t))
    return box


def _state(ttl: float | None):
    belief = IdlenessBelief(GRAPH.n_vertices)
    belief.amin = 4
    return belief, [-1] * N_TEAM, [0] * GRAPH.n_vertices, IntentExpiry(GRAPH, ttl, N_TEAM)


MESSAGES = st.lists(st.tuples(st.integers(0, 5), st.integers(0, 8), st.integers(0, 8),
                              st.floats(0.0, 50.0), st.integers(0, 9).map(lambda x: x == 0)),
                    max_size=40)


@settings(max_examples=200, deadline=None)
@given(MESSAGES, st.sampled_from([None, 100.0]), st.integers(0, 2))
def test_intent_loop_equals_general_loop(msgs, ttl, me):
    box = _box(msgs)
    a_belief, a_intent, a_counts, a_exp = _state(ttl)
    b_belief, b_intent, b_counts, b_exp = _state(ttl)
    apply_arrival_messages(list(box), a_belief, a_intent, a_counts, me, (INTENT,), a_exp)
    apply_intent_messages(list(box), b_belief, b_intent, b_counts, me, b_exp)
    assert a_belief.last == b_belief.last, "last-visit times differ between the two loops"
    assert a_belief.amin == b_belief.amin, "the cached idlest vertex differs"
    assert a_intent == b_intent, f"intention slots differ: {a_intent} vs {b_intent}"
    assert a_counts == b_counts, f"per-vertex counts differ: {a_counts} vs {b_counts}"
    assert a_exp.held == b_exp.held, "the held (message, time) pairs differ"
    assert sum(b_counts) == sum(1 for k in b_intent if k >= 0), "counts do not match the slots"


def test_silent_sender_expires_and_live_one_does_not():
    belief, intent, counts, exp = _state(100.0)
    box = [(Message(1, INTENT, (0, 1)), 10.0), (Message(2, INTENT, (3, 4)), 10.0)]
    apply_intent_messages(box, belief, intent, counts, 0, exp)
    assert counts[1] == 1 and counts[4] == 1, "both intentions should be counted"
    life = exp.lifetime(0, 1)
    assert math.isclose(life, 100.0 * max(1.0, float(GRAPH.adjacency_lengths[0][1]))), "lifetime rule"
    # robot 2 keeps talking, robot 1 falls silent
    t = 10.0 + life * 0.6
    apply_intent_messages([(Message(2, INTENT, (4, 5)), t)], belief, intent, counts, 0, exp)
    exp.expire(intent, counts, 10.0 + life + 1.0)
    assert intent[1] == -1 and counts[1] == 0, "the silent sender's intention did not expire"
    assert intent[2] == 5 and counts[5] == 1, "the live sender's fresh intention expired"


def test_joined_sender_gets_a_slot():
    belief, intent, counts, exp = _state(100.0)
    apply_intent_messages([(Message(7, INTENT, (2, 5)), 3.0)], belief, intent, counts, 0, exp)
    assert len(intent) == 8 and intent[7] == 5, "a sender id beyond the team did not get a slot"
    assert len(exp.held) == 8 and exp.held[7][1] == 3.0, "expiry did not record the joiner's message"
