"""Options of a user's ``SamplerV2``, set by name and checked: :func:`apply_sampler_options`.

qiskit-ibm-runtime's ``SamplerV2`` carries its execution options on ``sampler.options`` (pydantic
models: ``twirling.enable_gates``, ``twirling.enable_measure``, ``twirling.num_randomizations``,
``dynamical_decoupling.enable``, ``dynamical_decoupling.sequence_type``, ``execution.rep_delay``,
``default_shots``, …); Aer's ``SamplerV2`` has ``backend_options`` and ``run_options`` dicts.
qbrl runs whatever the sampler is configured with, so options are set on the sampler before it is
handed to qbrl::

    from qiskit_ibm_runtime import SamplerV2
    from qbrl.quantum.sampler_options import apply_sampler_options
    sampler = apply_sampler_options(SamplerV2(mode=backend), {
        "twirling": {"enable_gates": True, "num_randomizations": 32},
        "dynamical_decoupling.enable": True,   # dotted paths work too
    })
    qbrl.quantum.rejection_sample(ddn, b, a, o, backend=sampler, ...)

(``make_executor(sampler, options={...})`` does the same). Nested mappings and dotted keys are
flattened to paths; every path is checked against the option models' fields before anything is
set, so a misspelt name raises ``ValueError`` naming the path and the fields that exist there,
and a value the model refuses (pydantic's validation) raises ``ValueError`` with its reason.
Setting the same option twice in one call is an error.

Refused, with the reason: a fixed simulator seed (``simulator.seed_simulator`` of a runtime
sampler, ``run_options.seed_simulator`` of Aer's), which would repeat the same random numbers in
every job, so qbrl's rounds would not be independent (qbrl seeds every Aer job from ``rng=``);
and ``backend_options`` of Aer's ``SamplerV2``, which it reads only when it is built (build it
with ``SamplerV2(options={"backend_options": {...}})`` or use
:func:`qbrl.quantum.noise.noisy_backend`).

In qiskit-ibm-runtime's *local* mode (``SamplerV2(mode=FakeKingston())``) twirling and dynamical
decoupling are server-side features: the runtime drops them with a warning ("have no effect in
local testing mode") and runs the circuits on Aer as they are. They take effect on a device.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Any

__all__ = ["apply_sampler_options", "option_fields"]


def option_fields(obj: Any) -> tuple[str, ...] | None:
    """The option names an options object holds (pydantic model, dataclass, ``Options`` or a
    dict's keys); None for a leaf value."""
    fields = getattr(type(obj), "model_fields", None)  # pydantic v2 (qiskit-ibm-runtime >= 0.30)
    if isinstance(fields, Mapping):
        return tuple(fields)
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return tuple(f.name for f in dataclasses.fields(obj))
    if isinstance(obj, Mapping):
        return tuple(str(k) for k in obj)
    if hasattr(obj, "__dict__") and type(obj).__name__.endswith("Options"):
        return tuple(k for k in vars(obj) if not k.startswith("_"))
    return None


def _flatten(options: Mapping, prefix: tuple[str, ...] = ()) -> list[tuple[tuple[str, ...], Any]]:
    out = []
    for key, value in options.items():
        if not isinstance(key, str) or not key or any(not p for p in key.split(".")):
            raise ValueError(f"option names must be non-empty strings (dotted paths allowed), got {key!r}")
        path = prefix + tuple(key.split("."))
        if isinstance(value, Mapping) and value:
            out += _flatten(value, path)
        else:
            out.append((path, value))
    return out


def _resolve(root: Any, path: tuple[str, ...], label: str) -> tuple[Any, str]:
    """``(parent object, last name)`` of ``path`` under ``root``, checking every name."""
    obj = root
    for i, name in enumerate(path):
        fields = option_fields(obj)
        where = ".".join(path[:i]) or "options"
        if fields is None:
            raise ValueError(f"{label}: option {'.'.join(path)!r}: {where!r} is a value "
                             f"({type(obj).__name__}), not a group of options")
        is_dict = isinstance(obj, Mapping)
        if name not in fields and not is_dict:
            known = ", ".join(sorted(fields)) or "none"
            raise ValueError(f"{label}: unknown option {'.'.join(path)!r} (no {name!r} in {where}; "
                             f"{where} has: {known})")
        if i == len(path) - 1:
            return obj, name
        obj = obj[name] if is_dict else getattr(obj, name)
        if is_dict and obj is None:
            raise ValueError(f"{label}: option {'.'.join(path)!r}: {'.'.join(path[:i + 1])!r} is None")
    raise AssertionError("unreachable")


def apply_sampler_options(sampler: Any, options: Mapping[str, Any] | None) -> Any:
    """Set ``options`` (nested mapping and/or dotted paths) on ``sampler.options`` and return the
    sampler. All paths are checked first (nothing is set when one is unknown); see the module
    docstring. ``None`` or ``{}`` leaves the sampler as it is."""
    if options is None:
        return sampler
    if not isinstance(options, Mapping):
        raise TypeError(f"options must be a mapping of option names to values, got {type(options).__name__}")
    label = type(sampler).__name__
    root = getattr(sampler, "options", None)
    if root is None or option_fields(root) is None:
        raise ValueError(f"{label} has no options to set (sampler.options is {type(root).__name__})")
    items = _flatten(options)
    _check_refused(sampler, [p for p, _ in items], label)
    targets = [(_resolve(root, path, label), path, value) for path, value in items]
    for (parent, name), path, value in targets:
        _set(parent, name, value, path, label)
    return sampler


def _check_refused(sampler: Any, paths: list[tuple[str, ...]], label: str) -> None:
    """Raise ``ValueError`` for an option qbrl refuses (a fixed simulator seed, Aer's
    ``backend_options``) or one given twice."""
    from qiskit_aer.primitives import SamplerV2 as AerSamplerV2

    for path in paths:
        if path[-1] == "seed_simulator" and path[:-1] in (("simulator",), ("run_options",)):
            raise ValueError(f"{label}: option {'.'.join(path)!r} would fix the simulator seed of every job, so "
                             "qbrl's rounds would repeat the same random numbers; leave it unset (qbrl seeds every "
                             "Aer job from rng=)")
        if isinstance(sampler, AerSamplerV2) and path[0] == "backend_options":
            raise ValueError(f"{label}: Aer's SamplerV2 reads backend_options only when it is built; build it with "
                             "SamplerV2(options={'backend_options': {...}}) (or qbrl.quantum.noise.noisy_backend)")
    dup = sorted({".".join(p) for p in paths if paths.count(p) > 1})
    if dup:
        raise ValueError(f"{label}: option(s) given twice: {', '.join(dup)}")


def _set(parent: Any, name: str, value: Any, path: tuple[str, ...], label: str) -> None:
    """Set option ``name`` of ``parent`` (a mapping or an options object); a refused value raises
    ``ValueError`` with the model's reason."""
    try:
        if isinstance(parent, Mapping):
            parent[name] = value
        else:
            setattr(parent, name, value)
    except Exception as exc:  # pydantic.ValidationError, TypeError, ...
        msg = str(exc).splitlines()
        detail = "; ".join(m.strip() for m in msg[1:3] if m.strip()) or (msg[0] if msg else type(exc).__name__)
        raise ValueError(f"{label}: invalid value {value!r} for option {'.'.join(path)!r}: {detail}") from exc
