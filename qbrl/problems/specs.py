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
    body = spec[len(family) + 1:].strip()
    params: dict[str, Any] = {}
    for item in filter(None, (p.strip() for p in body.split(","))):
        key, eq, text = item.partition("=")
        key, text = key.strip(), text.strip()
        if not eq or not text:
            raise ValueError(f"{family} spec {spec!r}: {item!r} is not key=value")
        if key not in keys:
            raise ValueError(f"{family} spec {spec!r}: unknown key {key!r}; known: {sorted(keys)}")
        if key in params:
            raise ValueError(f"{family} spec {spec!r}: {key!r} given twice")
        typ = keys[key][0]
        if typ is int and len(text.lstrip("+-")) > 12:
            raise ValueError(f"{family} spec {spec!r}: {key}={text} is far too large")
        try:
            params[key] = typ(text) if typ is not int else int(text, 10)
        except ValueError:
            raise ValueError(f"{family} spec {spec!r}: {key}={text!r} is not {'an' if typ is int else 'a'} "
                             f"{typ.__name__}") from None
    return params
