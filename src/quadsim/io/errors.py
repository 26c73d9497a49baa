"""Bad user input as one line: the error type, keyed validator errors, and how messages read.

Every problem with a scenario, a sweep file or a ``--set`` override is a :class:`ScenarioError`
(``"<key>: <reason>"``). Schema validators raise :class:`KeyedValueError`;
:func:`error_from_validation` turns a pydantic ``ValidationError`` into the one error to report
(an unknown key first, with the nearest valid key suggested). :func:`value_reason` phrases the
type and bound errors of a scenario: what was expected, with the unit, and what was given.
"""

from __future__ import annotations

import datetime
import difflib
import math
from collections.abc import Callable, Mapping
from typing import Any, get_args

from pydantic import BaseModel, ValidationError

#: Tags of the unions that pick their branch by shape (a vector or a table, :mod:`quadsim.io.schema`);
#: pydantic puts them in error locations, key paths leave them out.
ROW_TAG, TABLE_TAG = "<row>", "<table>"


def one_line(text: str) -> str:
    """``text`` on one printable line: newlines, tabs and other control characters are escaped."""
    out = []
    for ch in str(text):
        code = ord(ch)
        if ch == "\n":
            out.append("\\n")
        elif ch == "\r":
            out.append("\\r")
        elif ch == "\t":
            out.append("\\t")
        elif code < 0x20 or code == 0x7F or 0x80 <= code < 0xA0 or ch in "\u2028\u2029\x85":
            out.append(f"\\u{code:04x}")
        elif 0xD800 <= code < 0xE000:  # lone surrogates (from undecodable file names) cannot be printed
            out.append(f"\\u{code:04x}")
        else:
            out.append(ch)
    return "".join(out)


class ScenarioError(ValueError):
    """Bad scenario input. ``str(error)`` is ``"<key>: <reason>"``, ready for one line on stderr.

    Both parts are made single-line (control characters escaped), so a key or value taken from
    the user's file can never split the message.
    """

    def __init__(self, key: str, reason: str) -> None:
        self.key = one_line(key)
        self.reason = one_line(reason)
        super().__init__(f"{self.key}: {self.reason}" if self.key else self.reason)


class KeyedValueError(ValueError):
    """Raised inside schema validators; becomes a :class:`ScenarioError` (:func:`error_from_validation`).

    ``key`` is relative to the table whose validator raises it (``"speed_max"`` in ``[motors]``
    reads ``motors.speed_max``); the root model's validators name whole key paths.
    """

    def __init__(self, key: str, reason: str) -> None:
        super().__init__(f"{key}: {reason}")
        self.key, self.reason = key, reason


# ----------------------------------------------------------------------------------------------
# From a pydantic ValidationError to one ScenarioError

#: ``reason(err, loc)``: the reason of a pydantic error (``err``) at key location ``loc``.
Reason = Callable[[dict[str, Any], list[Any]], str]


def error_from_validation(exc: ValidationError, root: type[BaseModel], reason: Reason, *,
                          error: type[ScenarioError] = ScenarioError, empty: str = "scenario",
                          missing_hints: Mapping[str, str] | None = None,
                          fold_case: bool = True) -> ScenarioError:
    """The one error to report for ``exc`` (validating ``root``).

    An unknown key (usually a typo) explains the "missing" errors that come with it, so it is
    reported first, with the nearest valid key (:func:`suggest`) or the keys valid there. A
    :class:`KeyedValueError` keeps its key and reason; a missing key reads ``missing (required)``,
    plus ``missing_hints[table]`` for a key of that table; every other error is ``reason(err, loc)``.
    ``empty`` names the root in key paths, ``error`` is the type returned.
    """
    errors = exc.errors(include_url=False)
    err = next((e for e in errors if e["type"] == "extra_forbidden"), errors[0])
    loc = list(err["loc"])
    kind = err["type"]
    inner = (err.get("ctx") or {}).get("error") if kind == "value_error" else None
    if isinstance(inner, KeyedValueError):
        table = key_path([p for p in loc if not is_union_tag(p)], empty="")
        return error(f"{table}.{inner.key}" if table and inner.key else table or inner.key, inner.reason)
    if kind == "extra_forbidden":
        loc = [p for p in loc[:-1] if not is_union_tag(p)] + loc[-1:]
        valid = fields_at(root, loc[:-1])
        hint = suggest(str(loc[-1]), valid, fold_case=fold_case)
        if not hint and valid:
            hint = f" (valid keys here: {', '.join(valid)})"
        return error(key_path(loc, empty), f"unknown key{hint}")
    loc = [p for p in loc if not is_union_tag(p)]
    if kind == "missing":
        table = field_name(loc[:-1]) if loc and isinstance(loc[-1], str) else None
        hint = (missing_hints or {}).get(table) if table else None
        return error(key_path(loc, empty), f"missing (required; {hint})" if hint else "missing (required)")
    return error(key_path(loc, empty), reason(err, loc))


def key_path(loc: list[Any], empty: str = "scenario") -> str:
    """``["vehicle", "rotors", 2, "spin"]`` -> ``vehicle.rotors[2].spin``; odd keys are quoted as in TOML.

    ``empty`` names the root (``scenario``, ``sweep``).
    """
    out = ""
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
            continue
        name = str(part)
        if not name or not all(c.isascii() and (c.isalnum() or c in "_-") for c in name):
            name = '"' + name.replace("\\", "\\\\").replace('"', '\\"') + '"'
        out += f".{name}" if out else name
    return out or empty


def field_name(loc: list[Any]) -> str:
    """The field a location is in, indices left out: ``vehicle.rotors.position`` (tables of units, hints)."""
    return ".".join(p for p in loc if isinstance(p, str))


def is_union_tag(part: Any) -> bool:
    """True for a location part that pydantic adds for a union branch or a validator (not a key)."""
    return isinstance(part, str) and (part in (ROW_TAG, TABLE_TAG, "float", "int", "str", "bool")
                                      or part.startswith(("list[", "function-", "literal[")))


def fields_at(root: type[BaseModel], loc: list[Any]) -> list[str]:
    """The keys valid in the table at ``loc`` below ``root`` (empty where it is not a model)."""
    model: Any = root
    for part in loc:
        if isinstance(part, int):
            continue
        model = _model_in(model.model_fields[part].annotation) if part in getattr(model, "model_fields", {}) else None
        if model is None:
            return []
    return list(model.model_fields)


def _model_in(annotation: Any) -> Any:
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return annotation
    for arg in get_args(annotation):
        found = _model_in(arg)
        if found is not None:
            return found
    return None


def suggest(word: str, options: list[str] | tuple[str, ...], fold_case: bool = True) -> str:
    """``" (did you mean 'x'?)"`` for the nearest of ``options``, else ``""``.

    With ``fold_case`` a word that differs only in case is suggested too (difflib does not find
    ``ned`` close to ``NED``).
    """
    close = difflib.get_close_matches(word, list(options), n=1, cutoff=0.6)
    if not close and fold_case:
        close = [o for o in options if o.lower() == word.lower()][:1]
    return f" (did you mean '{close[0]}'?)" if close else ""


# ----------------------------------------------------------------------------------------------
# How a scenario's value errors read: what the key expects and what was given

_EXPECTED = {  # pydantic error type -> what the key expects
    "float_type": "a number", "float_parsing": "a number", "int_type": "an integer", "int_parsing": "an integer",
    "bool_type": "true or false", "bool_parsing": "true or false", "string_type": "a string",
    "list_type": "a list", "dict_type": "a table", "model_type": "a table", "model_attributes_type": "a table",
}

#: Largest finite float64; an integer beyond it cannot be a number of the scenario.
FLOAT_MAX = 1.7976931348623157e308

_BOUNDS = {"greater_than": (">", "gt"), "greater_than_equal": (">=", "ge"),
           "less_than": ("<", "lt"), "less_than_equal": ("<=", "le")}


def value_reason(err: dict[str, Any], loc: list[Any], units: Mapping[str, str] | None = None,
                 hints: Mapping[str, str] | None = None) -> str:
    """The reason of a type, bound, length or choice error at ``loc`` (union tags removed).

    ``units`` (field -> unit) are shown with bounds; ``hints`` (field -> accepted forms) are
    added to "expected a list" errors of the whole field.
    """
    kind = err["type"]
    field = field_name(loc)
    unit = (units or {}).get(field)
    given_value = err.get("input")
    ctx = err.get("ctx") or {}
    if kind == "finite_number":
        return f"must be a finite number, got {show(given_value)}"
    if kind in ("float_type", "float_parsing") and isinstance(given_value, int) and not isinstance(given_value, bool) \
            and abs(given_value) > FLOAT_MAX:
        return f"must be a finite number, got an integer of {given_value.bit_length()} bits (too large for a float)"
    if kind in _BOUNDS:
        op, bound = _BOUNDS[kind]
        return f"must be {op} {show(ctx.get(bound))}{' ' + unit if unit else ''}, got {show(given_value)}"
    if kind in ("too_short", "too_long"):
        lo, hi = ctx.get("min_length"), ctx.get("max_length")
        n = ctx.get("actual_length", len(given_value) if isinstance(given_value, list) else "?")
        want = _length_wanted(field, kind, lo, hi, not isinstance(loc[-1], int))
        return f"expected {want}, got {n} item{'s' if n != 1 else ''}: {show(given_value)}"
    if kind == "literal_error":
        options = _literal_options(ctx.get("expected", ""))
        hint = suggest(given_value, options) if isinstance(given_value, str) else ""
        return f"expected {_or(options)}, got {given(given_value)}{hint}"
    if kind in _EXPECTED:
        want = _EXPECTED[kind]
        hint = (hints or {}).get(field) if kind == "list_type" and not any(isinstance(p, int) for p in loc) else None
        if hint:
            want = f"{want} ({hint})"
        return f"expected {want}, got {given(given_value)}"
    msg = err["msg"]
    return f"{msg[0].lower()}{msg[1:]}, got {given(given_value)}"


def _length_wanted(field: str, kind: str, lo: Any, hi: Any, outer: bool) -> str:
    item = "numbers" if field not in ("vehicle.rotors",) else "rotors"
    if 3 in (lo, hi) and field != "vehicle.rotors":  # every 3-length constraint is exact: vectors, 3x3 rows
        return "3 rows of 3 numbers (a 3x3 matrix)" if field == "vehicle.inertia" and outer else "a list of 3 numbers"
    if lo is not None and lo == hi:
        return f"a list of {lo} {item}"
    if kind == "too_short":
        return f"at least {lo} {item if lo != 1 else item[:-1]}"
    return f"at most {hi} {item}"


def _literal_options(expected: str) -> list[str]:
    """``"'rk4', 'euler' or 'RK45'"`` -> ``["rk4", "euler", "RK45"]`` (or the numbers as text)."""
    items = [p.strip() for p in expected.replace(" or ", ",").split(",") if p.strip()]
    return [p[1:-1] if len(p) >= 2 and p[0] == p[-1] == "'" else p for p in items]


def _or(options: list[str]) -> str:
    shown = [o if o.lstrip("+-").isdigit() else f"'{o}'" for o in options]
    if len(shown) <= 1:
        return "".join(shown)
    return f"{', '.join(shown[:-1])} or {shown[-1]}"


# ----------------------------------------------------------------------------------------------
# Values as the user wrote them


def num(x: float) -> str:
    """A number as a user typed it: 0.65, -1, 3.13e-05, nan, inf."""
    if isinstance(x, bool):
        return "true" if x else "false"
    if isinstance(x, int):
        return str(x)
    x = float(x)
    if math.isnan(x):
        return "nan"
    if math.isinf(x):
        return "inf" if x > 0 else "-inf"
    return f"{x:.10g}"


def show(value: Any, limit: int = 60) -> str:
    """A value in TOML notation, shortened to about ``limit`` characters, on one line."""
    text = _toml(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."


def _toml(value: Any, depth: int = 0) -> str:
    if depth > 20:
        return "..."
    if isinstance(value, (bool, int, float)):
        return num(value)
    if isinstance(value, str):
        return one_line(repr(value))
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_toml(v, depth + 1) for v in value[:20]) + (", ..." if len(value) > 20 else "") + "]"
    if isinstance(value, dict):
        items = list(value.items())
        body = ", ".join(f"{k} = {_toml(v, depth + 1)}" for k, v in items[:20])
        return "{" + body + (", ..." if len(items) > 20 else "") + "}"
    if value is None:
        return "nothing"
    return one_line(str(value))


def given(value: Any) -> str:
    """``the string 'abc'``, ``the boolean true``, ``the list [1, 2]``: what the user gave, with its type."""
    if isinstance(value, bool):
        kind = "the boolean"
    elif isinstance(value, (int, float)):
        kind = "the number"
    elif isinstance(value, str):
        kind = "the string"
    elif isinstance(value, (list, tuple)):
        kind = "the list"
    elif isinstance(value, dict):
        kind = "the table"
    elif isinstance(value, (datetime.datetime, datetime.date, datetime.time)):
        kind = "the date/time"
    else:
        kind = "the value"
    return f"{kind} {show(value)}"
