"""``--set key.path=value`` overrides of raw scenario data (values are TOML literals).

Every problem is a :class:`~quadsim.io.errors.ScenarioError` naming the override's key path.
"""

from __future__ import annotations

import copy
import re
import tomllib
from collections.abc import Callable
from typing import Any

from quadsim.io.errors import ScenarioError, key_path

_PART = re.compile(r"([A-Za-z0-9_-]+)((?:\[\d+\])*)")  # a TOML bare key, then [i] indices

Defaults = dict[str, Any] | Callable[[dict[str, Any]], dict[str, Any] | None] | None


def parse_value(text: str) -> Any:
    """A TOML literal (number, bool, string, array, inline table); a bare word is a string."""
    try:
        parsed = tomllib.loads(f"v = {text}")
    except (ValueError, RecursionError):  # TOMLDecodeError, or an integer of more than 4300 digits
        return text
    return parsed["v"] if list(parsed) == ["v"] else text


def parse_key(path: str) -> list[str | int]:
    """``"initial.attitude[0]"`` -> ``["initial", "attitude", 0]``."""
    if not path:
        raise ScenarioError("--set", "missing key before '=' (expected e.g. vehicle.mass=0.7)")
    parts: list[str | int] = []
    for chunk in path.split("."):
        m = _PART.fullmatch(chunk)
        if not m:
            raise ScenarioError(path, "not a key path (expected e.g. vehicle.mass or initial.attitude[0])")
        parts.append(m.group(1))
        indices = re.findall(r"\[(\d+)\]", m.group(2))
        if any(len(i) > 9 for i in indices):
            raise ScenarioError(path, "index too large (more than 9 digits)")
        parts.extend(int(i) for i in indices)
    return parts


def _kind(value: Any) -> str:
    if isinstance(value, bool):
        return "a boolean"
    if isinstance(value, (int, float)):
        return "a number"
    if isinstance(value, str):
        return "a string"
    if isinstance(value, dict):
        return "a table"
    return type(value).__name__


def set_key(data: dict[str, Any], path: str, value: Any, defaults: dict[str, Any] | None = None) -> dict[str, Any]:
    """Return a copy of ``data`` with ``path`` set to ``value``.

    Missing tables are created as needed. A list or table that the path indexes into but that
    ``data`` lacks is copied from ``defaults`` (same layout as ``data``, e.g. the keys a vehicle
    preset supplies) when it is there, so ``vehicle.inertia[2]=0.02`` works on a preset vehicle.
    """
    out = copy.deepcopy(data)
    parts = parse_key(path)
    node: Any = out
    dflt: Any = defaults
    for depth, (here, nxt) in enumerate(zip(parts, parts[1:])):
        where = key_path(parts[:depth], empty="")
        if isinstance(here, int):
            _check_index(node, here, path, where)
            node = node[here]
            dflt = dflt[here] if isinstance(dflt, list) and here < len(dflt) else None
            continue
        _check_table(node, here, path, where)
        sub = dflt.get(here) if isinstance(dflt, dict) else None
        if here not in node:
            if isinstance(nxt, int):
                if not isinstance(sub, list):
                    raise ScenarioError(path, f"{key_path(parts[:depth + 1], empty='')} is not set, so it has no "
                                              f"entry [{nxt}]")
                node[here] = copy.deepcopy(sub)
            elif isinstance(sub, dict):
                node[here] = copy.deepcopy(sub)
            else:
                node[here] = {}
        node = node[here]
        dflt = sub
    last = parts[-1]
    where = key_path(parts[:-1], empty="")
    if isinstance(last, int):
        _check_index(node, last, path, where)
    else:
        _check_table(node, last, path, where)
    node[last] = value
    return out


def _check_index(node: Any, i: int, path: str, where: str) -> None:
    """``node`` (at ``where`` of the override ``path``) must be a list with an entry ``i``."""
    if not isinstance(node, list):
        raise ScenarioError(path, f"{where} is {_kind(node)}, not a list: it cannot be indexed")
    if i >= len(node):
        raise ScenarioError(path, f"index {i} is out of range ({where} has {len(node)} "
                                  f"entr{'y' if len(node) == 1 else 'ies'})")


def _check_table(node: Any, key: str, path: str, where: str) -> None:
    """``node`` (at ``where`` of the override ``path``) must be a table, to hold ``key``."""
    if not isinstance(node, dict):
        raise ScenarioError(path, f"{where} is {_kind(node)}, not a table: it has no key '{key}'")


def apply_overrides(data: dict[str, Any], overrides: list[str] | tuple[str, ...],
                    defaults: Defaults = None) -> dict[str, Any]:
    """Apply ``key.path=value`` strings in order.

    ``defaults`` (a dict, or a function of the data so far returning one) supplies lists and
    tables that an indexed path needs but the data lacks; see :func:`set_key`.
    """
    for item in overrides:
        if "=" not in item:
            raise ScenarioError(item.strip() or "--set", "override must look like key.path=value "
                                                         "(e.g. --set vehicle.mass=0.7)")
        key, text = item.split("=", 1)
        base = defaults(data) if callable(defaults) else defaults
        data = set_key(data, key.strip(), parse_value(text.strip()), base)
    return data
