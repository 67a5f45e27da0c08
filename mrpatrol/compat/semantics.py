"""Simulator semantics: what ``Scenario(semantics="magesim")`` sets (issue 15).

``semantics`` names a bundle of existing Scenario fields and strategy parameters, so that
a run means what it meant in another simulator; nothing here is a special case inside
the engine or a strategy. ``"mrpatrol"`` (the default) sets nothing.

``"magesim"`` is MAGESim as its source runs the paper's communication study (github
jward0/magesim, branch dynamic_environment 2021a93, the branch with ``comm_failure``):

========================  ===================================================================
what MAGESim does          mrpatrol
========================  ===================================================================
synchronous time steps     ``motion="stepped"`` (:mod:`mrpatrol.sim.stepped`) with ``dt``, 1 s by
of one world unit          default: ``magesim.jl``'s loop moves ``step_size = 1.0`` world units
(``agent_step!``)          a step (metres on the paper's maps), i.e. ``speed·dt``; movement left
                           over at a node is lost (``src/agent/dynamics.jl``,
                           ``calculate_next_position``). ``dt`` stays the user's
one loss draw per message  ``loss_mode="per_message"`` (``pass_messages!`` in
(``pass_messages!``)       ``src/agent/message_passer.jl``: ``rand() > comm_failure`` once per
                           message taken from an outbox, then every receiver in range)
SPNS/MNS broadcast the     SUNS, MNS: ``share_idleness_log=True``
whole idleness log and     (``make_decisions_SPNS!`` in ``src/agent/strategies.jl`` enqueues
the goal                   ``IdlenessLogMessage`` and ``GoingToMessage``;
                           :mod:`mrpatrol.strategies.idleness_log`)
distances normalised from  SUNS, MNS: ``distance_norm="current"`` (``distances /
the current node           maximum(distances)`` from ``agent.graph_position``)
always SEBS-style          SUNS, MNS: ``long_range="never"`` (``do_sebs_style`` at every
neighbour choice           decision; no long-range branch on this branch)
goals never forgotten      SUNS, MNS, SEBS: ``intent_ttl=None`` (``other_targets`` and
                           ``intention_log`` are only overwritten)
Flux ``leakyrelu``         MNS: ``activation="julia"`` (``minimal_nn``)
SEBS: gain per metre,      SEBS: ``gain_units="ms"``, ``map_table=False`` (``calculate_gain``:
G1 = 0.1, G2 = 100         ``idleness_log[n] / adj[pos, n]``; ``sebs_gains`` 0.1, 100)
========================  ===================================================================

MAGESim's SEBS sends ``ArrivedAtNodeMessageSEBS(node, target)`` — mrpatrol's
``intent(reached, next)`` — and *not* its idleness log, so ``share_idleness_log`` stays off
for SEBS under ``"magesim"`` (issue 15 says otherwise; the source rules). Strategy parameters
the user gives win over these; a Scenario field the user sets to a value other than its
default and the semantics' value is an error (a default is taken as "not set", since sweep
specs and the CLI always pass one).

Not reproduced (docs/compat.md lists them): MAGESim's one-step message latency (messages
read at the next step; mrpatrol delivers at once), range measured after the step rather
than at send time, SEBS's intention factor on neighbours nobody announced
(2^N/(2^N − 1) there, 1 here) and its first-index tie break (random here).
"""

from __future__ import annotations

from typing import Any

from mrpatrol.errors import ConfigError

#: the semantics a Scenario accepts (the first is the default)
SEMANTICS = ("mrpatrol", "magesim")

#: Scenario fields each semantics sets
FIELDS: dict[str, dict[str, Any]] = {
    "mrpatrol": {},
    "magesim": {"loss_mode": "per_message", "motion": "stepped"},
}

_NEURAL = {"share_idleness_log": True, "distance_norm": "current", "long_range": "never",
           "intent_ttl": None}
#: strategy parameters each semantics sets (under the user's own), by registry name
PARAMS: dict[str, dict[str, dict[str, Any]]] = {
    "mrpatrol": {},
    "magesim": {
        "suns": dict(_NEURAL),
        "mns": {**_NEURAL, "activation": "julia"},
        "sebs": {"gain_units": "ms", "map_table": False, "intent_ttl": None},
    },
}


def apply_semantics(data: dict[str, Any], defaults: dict[str, Any]) -> dict[str, Any]:
    """Scenario input ``data`` with its ``semantics`` applied (a new dict; ``data`` as is
    when the semantics sets nothing).

    Parameters
    ----------
    data
        The keyword arguments of a Scenario (plain values).
    defaults
        The Scenario fields' defaults (a field at its default counts as not set).

    Raises
    ------
    ConfigError
        A field set to a value that contradicts the semantics (one line naming both).

    Examples
    --------
    >>> d = apply_semantics({"semantics": "magesim", "strategy": "mns"}, {"loss_mode": "per_recipient"})
    >>> d["loss_mode"], d["params"]["share_idleness_log"], d["params"]["activation"]
    ('per_message', True, 'julia')
    """
    name = data.get("semantics", SEMANTICS[0])
    if name not in FIELDS:  # the field's own check names the choices
        return data
    fields, by_strategy = FIELDS[name], PARAMS[name]
    if not fields and not by_strategy:
        return data
    out = dict(data)
    for key, value in fields.items():
        given = out.get(key, defaults.get(key))
        if given != value and given != defaults.get(key):
            raise ConfigError(f"semantics {name!r} sets {key} to {value!r}; drop {key}={given!r} "
                              f"or use semantics 'mrpatrol'")
        out[key] = value
    strategy = out.get("strategy", defaults.get("strategy"))
    if isinstance(strategy, str):
        from mrpatrol.strategies.registry import canonical_name

        try:
            strategy = canonical_name(strategy)
        except ConfigError:
            return out  # the strategy field's own check reports it
        extra = by_strategy.get(strategy)
        if extra:
            params = out.get("params") or {}
            if isinstance(params, dict):
                out["params"] = {**extra, **params}
    return out
