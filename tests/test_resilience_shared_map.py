"""graph_knowledge="shared": robots pass on map changes they saw themselves in messages."""

from __future__ import annotations

import numpy as np

import mrpatrol
from mrpatrol.graph.spec import resolve_map
from mrpatrol.sim.engine import Engine
from mrpatrol.sim.events import parse_event_arg, prepare_events
from mrpatrol.strategies.registry import get_strategy

MAP = "grid:5x5:5.7"
EVENTS = ["600:close:6-7", "900:close:12-13", "1500:open:6-7"]
CR = get_strategy("cr")


class Recording(CR):
    """CR that logs (t, last vertex reached, edges) at every on_graph_change."""

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self.log: list[tuple[float, int, list[tuple[int, int]]]] = []
        self.at = -1

    def on_start(self, v, t):
        self.at = v
        return super().on_start(v, t)

    def on_arrival(self, v, t):
        self.at = v
        return super().on_arrival(v, t)

    def on_graph_change(self, t, changed):
        self.log.append((t, self.at, list(changed)))
        return super().on_graph_change(t, changed)


def _engine(knowledge: str, **kw) -> Engine:
    g = resolve_map(MAP)
    concrete = prepare_events([parse_event_arg(e) for e in EVENTS], g, 4, 3600.0, 1)
    return Engine(g, Recording, {}, 4, [0, 24, 4, 20], duration=3600.0, seed=1, events=concrete,
                  graph_knowledge=knowledge, **kw)


def test_local_robots_learn_only_at_endpoints() -> None:
    eng = _engine("local")
    trace = eng.run()
    for st in eng.strategies:
        for t, at, edges in st.log:
            assert all(at in e for e in edges), f"robot {st.agent_id} learnt {edges} at {at}, t={t}"
    assert int(trace.messages_sent.sum()) == 0, "CR sends nothing under local knowledge"


def test_shared_robots_hear_of_changes_they_did_not_reach() -> None:
    eng = _engine("shared")
    trace = eng.run()
    heard = [(st.agent_id, t, at, e) for st in eng.strategies for t, at, e in st.log
             if not all(at in x for x in e)]
    assert heard, "under shared knowledge some robot must learn a change away from its endpoints"
    first_hand = {}
    for st in eng.strategies:
        for t, at, edges in st.log:
            for e in edges:
                if at in e:
                    first_hand.setdefault(e, []).append(t)
    for _, t, _, edges in heard:
        for e in edges:
            assert any(t0 <= t for t0 in first_hand.get(e, [])), f"{e} heard at {t} before anyone saw it"
    assert int(trace.messages_sent.sum()) == sum(
        1 for st in eng.strategies for t, at, e in st.log if all(at in x for x in e)), \
        "one map message per first-hand discovery, counted as sent"
    assert trace.graph_knowledge == "shared"


def test_lost_map_messages_leave_local_knowledge() -> None:
    local = _engine("local", loss=1.0).run()
    shared = _engine("shared", loss=1.0).run()
    assert np.array_equal(local.visit_time, shared.visit_time)
    assert np.array_equal(local.visit_vertex, shared.visit_vertex), "all map messages lost = local"
    assert int(shared.messages_delivered.sum()) == 0 < int(shared.messages_sent.sum())


def test_shared_knowledge_through_the_api_for_every_strategy_kind() -> None:
    for s in ("mns", "sebs", "dtap"):
        r = mrpatrol.simulate(MAP, s, n_agents=4, duration=1800, seed=2, graph_knowledge="shared",
                              events=[parse_event_arg(e) for e in EVENTS[:2]])
        assert r.trace.n_visits > 0 and r.trace.graph_knowledge == "shared"
