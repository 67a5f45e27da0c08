"""Strategy registry: short names (patrolling_sim's, lower case) → Strategy classes.

Built-ins are imported lazily so the CLI starts fast; third-party strategies can
:func:`register` themselves. :func:`canonical_name` is the one place where a name as a user
writes it (``SEBS``, the authors' ``SPNS``, patrolling_sim's long ``Conscientious_Reactive``)
becomes a registry name; the Scenario, sweep specs and :func:`get_strategy` all use it.
"""

from __future__ import annotations

import importlib

from mrpatrol.errors import ConfigError
from mrpatrol.strategies.base import Strategy

_BUILTIN: dict[str, str] = {
    "random": "mrpatrol.strategies.random_walk:RandomWalk",
    "cr": "mrpatrol.strategies.cr:ConscientiousReactive",
    "mns": "mrpatrol.strategies.mns:MNS",
    "suns": "mrpatrol.strategies.suns:SUNS",
    "vns": "mrpatrol.strategies.vns:VNS",
    "gbs": "mrpatrol.strategies.gbs:GBS",
    "sebs": "mrpatrol.strategies.sebs:SEBS",
    "cbls": "mrpatrol.strategies.cbls:CBLS",
    "hcr": "mrpatrol.strategies.hcr:HCR",
    "hpcc": "mrpatrol.strategies.hpcc:HPCC",
    "er": "mrpatrol.strategies.er:ER",
    "cgg": "mrpatrol.strategies.cgg:CyclicTour",
    "msp": "mrpatrol.strategies.msp:MSP",
    "dtag": "mrpatrol.strategies.dtag:DTAGreedy",
    "dtap": "mrpatrol.strategies.dtap:DTAP",
}
_REGISTERED: dict[str, type[Strategy]] = {}


def register(cls: type[Strategy]) -> type[Strategy]:
    """Class decorator: make a :class:`Strategy` subclass available under ``cls.name``.

    The name (lower case) is then accepted wherever mrpatrol takes a strategy name:
    :func:`mrpatrol.simulate`, ``Scenario.strategy``, sweep specs. Run
    :func:`mrpatrol.testing.check_strategy` on a new strategy before trusting its results.

    Parameters
    ----------
    cls : type
        A subclass of :class:`mrpatrol.strategies.base.Strategy` with a non-empty ``name``.

    Returns
    -------
    type
        ``cls`` itself, so this works as a decorator.

    Raises
    ------
    ConfigError
        ``cls`` is not a Strategy subclass or has no name.

    Examples
    --------
    >>> import mrpatrol
    >>> from mrpatrol.strategies import Strategy, register, unregister
    >>> @register
    ... class StayPut(Strategy):
    ...     name = "stay_put"
    ...     def on_arrival(self, vertex, t):
    ...         return vertex, []
    >>> mrpatrol.simulate("cycle:4:10", "stay_put", n_agents=1, duration=30).trace.n_visits
    31
    >>> unregister("stay_put")
    """
    if not (isinstance(cls, type) and issubclass(cls, Strategy)):
        raise ConfigError(f"register: {cls!r} is not a Strategy subclass")
    if not cls.name:
        raise ConfigError(f"register: strategy class {cls.__name__} needs a non-empty 'name'")
    _REGISTERED[cls.name.lower()] = cls
    return cls


def unregister(name: str) -> None:
    """Remove a strategy added with :func:`register` (built-ins cannot be removed).

    Raises
    ------
    ConfigError
        No strategy of that name was registered.
    """
    key = name.lower()
    if key in _BUILTIN or key not in _REGISTERED:
        raise ConfigError(f"unregister: {name!r} is not a registered third-party strategy")
    del _REGISTERED[key]


def available_strategies() -> list[str]:
    return sorted(set(_BUILTIN) | set(_REGISTERED))


def canonical_name(name: str) -> str:
    """The registry name for ``name``: mrpatrol's own (any case) or a patrolling_sim / MAGESim name.

    mrpatrol's names win (``er``, ``random`` stay as they are); otherwise the algorithm table of
    :mod:`mrpatrol.compat.names` is consulted (``SPNS`` → ``suns``, ``RAND`` → ``random``,
    ``DTASSIPart`` → ``dtap``).

    Raises
    ------
    ConfigError
        One line: an unknown name (listing mrpatrol's and patrolling_sim's names), or a
        patrolling_sim algorithm mrpatrol does not implement (``SBS``).

    Examples
    --------
    >>> canonical_name("SPNS"), canonical_name("SEBS"), canonical_name("Conscientious_Reactive")
    ('suns', 'sebs', 'cr')
    """
    key = str(name).strip().lower()
    if key in _REGISTERED or key in _BUILTIN:
        return key
    from mrpatrol.compat.names import ps_strategy, supported_ps_names  # compat imports this module

    target = ps_strategy(name) if key else None
    if target is None:
        what = "is empty" if not key else f"unknown strategy {name!r}"
        raise ConfigError(f"{what} (known: {', '.join(available_strategies())}; "
                          f"patrolling_sim names: {', '.join(supported_ps_names())})")
    return target


def get_strategy(name: str) -> type[Strategy]:
    """The Strategy class for ``name`` (any spelling :func:`canonical_name` accepts)."""
    key = canonical_name(name)
    if key in _REGISTERED:
        return _REGISTERED[key]
    target = _BUILTIN[key]
    module, _, attr = target.partition(":")
    cls = getattr(importlib.import_module(module), attr)
    _REGISTERED[key] = cls
    return cls
