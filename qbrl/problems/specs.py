"""The ``family:key=value,...`` spec strings of generated problems (``random:``, ``search:``).

One parser for every family, so that each refuses the same mistakes with the same words: a
missing prefix, an item without ``=``, an unknown key, a key given twice, a value that is not of
the key's type (or an int of more than 12 digits). Range checks belong to the family, which knows
its limits; a family's missing keys too, so that its message can show its format.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

__all__ = ["parse_spec"]


def parse_spec(spec: str, family: str, keys: Mapping[str, tuple[type, Any]]) -> dict[str, Any]:
    """The typed ``{key: value}`` of ``spec`` = ``"<family>:k=v,..."`` (spaces around items ignored).

    ``keys`` maps each known key to ``(type, default)`` (int, float or str); only the keys given
    are returned. Every error is a ``ValueError`` that quotes the spec and names the culprit.

    >>> parse_spec("demo: n=3, x=0.5", "demo", {"n": (int, None), "x": (float, 1.0)})
    {'n': 3, 'x': 0.5}
    """
    if not isinstance(spec, str) or not spec.startswith(f"{family}:"):
        raise ValueError(f"{family} spec must start with '{family}:', got {spec!r}")
    where = f"{family} spec {spec!r}"
    body = spec[len(family) + 1:].strip()
    params: dict[str, Any] = {}
    for item in filter(None, (p.strip() for p in body.split(","))):
        key, text = _key_value(where, item, keys, params)
        params[key] = _typed(where, key, text, keys[key][0])
    return params


def _key_value(where: str, item: str, keys: Mapping[str, tuple[type, Any]], given: Mapping[str, Any]) -> tuple[str, str]:
    """``item`` = ``"key=value"`` split, the key known and not in ``given`` yet."""
    key, eq, text = item.partition("=")
    key, text = key.strip(), text.strip()
    if not eq or not text:
        raise ValueError(f"{where}: {item!r} is not key=value")
    if key not in keys:
        raise ValueError(f"{where}: unknown key {key!r}; known: {sorted(keys)}")
    if key in given:
        raise ValueError(f"{where}: {key!r} given twice")
    return key, text


def _typed(where: str, key: str, text: str, typ: type) -> Any:
    """``text`` as a ``typ`` (int, float or str); an int of more than 12 digits is refused."""
    if typ is int and len(text.lstrip("+-")) > 12:
        raise ValueError(f"{where}: {key}={text} is far too large")
    try:
        return typ(text) if typ is not int else int(text, 10)
    except ValueError:
        raise ValueError(f"{where}: {key}={text!r} is not {'an' if typ is int else 'a'} "
                         f"{typ.__name__}") from None
