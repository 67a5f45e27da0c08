"""YAML text → data, with a parse error as one :class:`ConfigError` line."""

from __future__ import annotations

from typing import Any

from mrpatrol.errors import ConfigError


def load_yaml(text: str, source: object, label: str = "YAML") -> Any:
    """``yaml.safe_load(text)``; an error becomes ``SOURCE: invalid LABEL at line N: problem``.

    Examples
    --------
    >>> load_yaml("a: [1, 2]", "spec.yaml")
    {'a': [1, 2]}
    >>> load_yaml("a: [1, 2", "s.yaml")
    Traceback (most recent call last):
    ...
    mrpatrol.errors.ConfigError: s.yaml: invalid YAML at line 1: expected ',' or ']', but got '<stream end>'
    """
    import yaml  # here, not at module level: ``import mrpatrol`` stays free of PyYAML

    try:
        return yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}" if mark is not None else ""
        problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
        raise ConfigError(f"{source}: invalid {label}{where}: {problem}") from None
