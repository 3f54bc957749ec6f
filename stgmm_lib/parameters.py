"""``stgmm reproduce -p NAME=VALUE``: a notebook parameter given on the command line, checked and typed.

A value is parsed to the type of the default the notebooks' parameters cells declare (``quick = False`` is a bool,
``n_jobs = -1`` an int, ``alpha = 0.05`` a float, ``ddf = "satterthwaite"`` a string, ``trajectories = None`` an
optional string), so ``-p alpha=0.1`` is a float and ``-p chain_episodes=2.5`` is refused. ``None`` switches off
an optional or string parameter. Refused, with the reason and the fix:

* the base parameters every notebook declares (:data:`BASE_FLAGS`): the command line has a flag for each, and the
  report states what the flags were, so ``-p quick=false`` could make the report say one thing while the notebooks
  did another;
* a name that none of the selected notebooks declares (the notebooks are named);
* a value that is not of the declared type.
"""

from __future__ import annotations

import ast
import math
import os
import re
from collections.abc import Mapping
from pathlib import Path

__all__ = ["BASE_FLAGS", "split_assignment", "declared_kind", "parse_value", "typed_parameters"]

BASE_FLAGS = {"out_dir": "--out DIR", "quick": "--quick (a full run: leave it out)", "seed": "--seed N",
              "data_dir": "--data DIR"}
"""The base parameters of every notebook and the ``stgmm reproduce`` flag that sets each."""

_TRUE, _FALSE = ("true", "yes", "on", "1"), ("false", "no", "off", "0")
_KIND_WORDS = {"bool": "true or false", "int": "a whole number", "float": "a number", "str": "text",
               "optional": "text or None"}


def split_assignment(text: str) -> tuple[str, str]:
    """``NAME=VALUE`` -> (name, value text); a ValueError when there is no ``=`` or the name is not an identifier."""
    name, sep, value = text.partition("=")
    if not sep or not name.strip().isidentifier():
        raise ValueError(f"-p expects NAME=VALUE, got {text!r}")
    return name.strip(), value


def declared_kind(default: str) -> str:
    """Kind of a parameter from its default as papermill reports it (source text): bool, int, float, str, optional."""
    try:
        value = ast.literal_eval(default)
    except (ValueError, SyntaxError):
        return "str"
    if value is None:
        return "optional"
    for kind in (bool, int, float, str):  # bool before int: True is an int too
        if isinstance(value, kind):
            return kind.__name__
    return "str"


def _as_path(text: str) -> str:
    """A relative path that exists, made absolute (the notebooks run in their own folder); other text unchanged."""
    looks_like_path = "/" in text or os.sep in text or "." in text
    if looks_like_path and not Path(text).is_absolute() and Path(text).expanduser().exists():
        return str(Path(text).expanduser().resolve())
    return text


def parse_value(text: str, kind: str) -> object:
    """The value of a ``-p`` text for a parameter of ``kind`` (:func:`declared_kind`); ValueError if it is not one."""
    stripped = text.strip()
    if kind in ("str", "optional"):
        if stripped in ("None", "none"):
            return None
        unquoted = re.fullmatch(r"(['\"])(.*)\1", stripped)
        return _as_path(unquoted.group(2) if unquoted else text)
    if kind == "bool":
        if stripped.lower() in _TRUE + _FALSE:
            return stripped.lower() in _TRUE
    elif kind == "int":
        if re.fullmatch(r"[+-]?\d+", stripped):
            return int(stripped)
    elif kind == "float":
        try:
            value = float(stripped)
        except ValueError:
            value = math.nan
        if math.isfinite(value):
            return value
    raise ValueError(f"{text!r} is not {_KIND_WORDS[kind]}")


def typed_parameters(assignments: list[tuple[str, str]], declared: Mapping[str, Mapping[str, dict]]) -> dict:
    """The ``-p`` assignments of a run, checked against the selected notebooks and parsed to the declared types.

    Parameters
    ----------
    assignments : list of (str, str)
        ``(name, value text)`` in command-line order (a later one wins).
    declared : mapping
        ``{notebook file name: papermill.inspect_notebook(notebook)}`` of the selected notebooks.

    Returns
    -------
    dict
        ``{name: value}``.

    Raises
    ------
    ValueError
        A base parameter (naming its flag), a name no selected notebook declares (naming the notebooks), or a value
        not of the declared type (naming the notebooks that declare it and their default).
    """
    values = {}
    for name, text in assignments:
        if name in BASE_FLAGS:
            raise ValueError(f"-p {name}=...: {name} is set by the command line; use {BASE_FLAGS[name]}, so that the "
                             "report states what the notebooks ran with")
        owners = {book: params[name] for book, params in declared.items() if name in params}
        if not owners:
            raise ValueError(f"-p {name}: none of the selected notebooks ({', '.join(declared)}) declares a parameter "
                             f"{name!r}")
        kinds = {declared_kind(p["default"]) for p in owners.values()}
        kind = next((k for k in ("bool", "int", "float", "str") if k in kinds), "optional")
        try:
            values[name] = parse_value(text, kind)
        except ValueError as err:
            defaults = ", ".join(f"{book}: {name} = {p['default']}" for book, p in owners.items())
            raise ValueError(f"-p {name}={text}: {err}; the notebooks declare {defaults}") from None
    return values
