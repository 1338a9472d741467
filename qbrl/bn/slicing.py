"""A query on a static network as a one-slice DDN, so the DDN compiler and sampler answer it.

For ``P(targets | e)`` the network is first pruned to the ancestral set of targets and evidence
(barren variables are dropped: the joint of an ancestral set is the marginal of the whole
network). The kept variables then take DDN roles:

- evidence variables that are **roots** become *action* variables: the compiler slices them out
  of their children's CPTs classically (no qubits). Conditioning a root on its value is the same
  as fixing it, so P(X | e) is unchanged;
- the other evidence variables become *observation* variables: the evidence is the observation,
  and the evidence oracle S_e marks it;
- every other kept variable becomes a slice-(t+1) *state* variable (same name, same CPT). Its
  slice-t twin (``name@t``) is a root nothing depends on, so the compiler prunes it: it costs no
  qubit, and the DDN's belief over the twins (uniform) does not enter any circuit or result.

With no non-root evidence (no evidence, or evidence on roots only) a constant observation
``@evidence`` (two values, always the first, one idle qubit) stands in, so S_e exists and every
shot accepts at k = 0 (P(e) = 1 on the sliced network).

Limit: the DDN holds its belief as a dense array over the twins, i.e. over the joint values of
the unobserved kept variables; more than :data:`MAX_JOINT_STATES` of them are refused
(:class:`qbrl.LimitExceeded`) before anything is built. (The statevector of the same variables
is at least as large, so a circuit backend could not simulate such a query either.)

:func:`one_slice` caches the conversion per (network, targets, evidence variables), weakly on the
network, so repeated queries (other evidence values included) reuse one DDN and with it every
compiled template in the executors' compile cache.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass

import numpy as np

from ..derived import DerivedCache
from ..errors import LimitExceeded, ModelError
from ..guards import qubit_width
from ..model import DynamicDecisionNetwork, Variable
from .network import StaticNetwork

__all__ = ["OneSlice", "one_slice", "MAX_JOINT_STATES", "CONSTANT_OBSERVATION"]

MAX_JOINT_STATES = 1 << 22  # joint values of the unobserved kept variables (the DDN's dense belief)
CONSTANT_OBSERVATION = "@evidence"
_CACHE = DerivedCache("bn.slice")


@dataclass(frozen=True, eq=False)
class OneSlice:
    """The one-slice DDN of a query pattern (targets and evidence variables; values vary).

    ``states`` (the DDN's ``next_states``, in that order), ``actions`` and ``observations`` are
    names of the static network's variables (``observations`` may be the constant stand-in
    :data:`CONSTANT_OBSERVATION`). ``compiled`` are the variables that get qubits, in qubit order.
    """

    net: StaticNetwork
    ddn: DynamicDecisionNetwork
    targets: tuple[str, ...]
    evidence: tuple[str, ...]
    states: tuple[str, ...]
    actions: tuple[str, ...]
    observations: tuple[str, ...]
    compiled: tuple[str, ...]

    @property
    def qubits(self) -> int:
        """Σ ceil(log2 card) over :attr:`compiled` (no ancilla): the register B acts on."""
        return sum(qubit_width(self.ddn.card(n)) for n in self.compiled)

    @property
    def constant_observation(self) -> bool:
        return self.observations == (CONSTANT_OBSERVATION,)

    @property
    def target_columns(self) -> tuple[int, ...]:
        """Columns of the targets in the sampler's ``(n, len(states))`` samples."""
        return tuple(self.states.index(t) for t in self.targets)

    def belief(self) -> np.ndarray:
        """The (irrelevant, uniform) belief over the pruned twins that every query passes."""
        return self.ddn.initial_belief()

    def action_index(self, evidence: Mapping[str, int]) -> int:
        """Joint action index of the root evidence values (indices)."""
        return self._joint(self.actions, evidence, self.ddn.action_shape)

    def observation_index(self, evidence: Mapping[str, int]) -> int:
        """Joint observation index of the other evidence values (indices)."""
        if self.constant_observation:
            return 0
        return self._joint(self.observations, evidence, self.ddn.observation_shape)

    def _joint(self, names: tuple[str, ...], evidence: Mapping[str, int], shape: tuple[int, ...]) -> int:
        if not names:
            return 0
        missing = [n for n in names if n not in evidence]
        if missing:
            raise ValueError(f"this one-slice network needs evidence on {list(names)}; missing {missing}")
        return int(np.ravel_multi_index([evidence[n] for n in names], shape))


def _variable(name: str, labels: tuple[str, ...], role: str, prev: str | None = None) -> Variable:
    """The DDN variable; labels that the DDN's label rule refuses (digits out of place) become indices."""
    try:
        return Variable(name, labels, role, prev=prev)
    except ModelError:
        return Variable(name, tuple(range(len(labels))), role, prev=prev)


def _twin_suffix(net: StaticNetwork) -> str:
    suffix = "@t"
    while any(n + suffix in net.values for n in net.variables):
        suffix += "@"
    return suffix


def _check_size(net: StaticNetwork, latent: tuple[str, ...], targets, evidence) -> None:
    joint = math.prod(net.card(n) for n in latent)
    if joint > MAX_JOINT_STATES:
        raise LimitExceeded(
            f"{net.name}: the query of {list(targets)} given {list(evidence)} keeps {len(latent)} unobserved "
            f"variables with {joint:.3g} joint values, above the limit of {MAX_JOINT_STATES:.3g} for the "
            "one-slice network's dense belief; refused before building it (give evidence on more of "
            "their ancestors, or fewer targets; qbrl.bn.exact_posterior answers it exactly)",
            what="one-slice joint states", value=joint, limit=MAX_JOINT_STATES)


def _roles(net: StaticNetwork, keep: tuple[str, ...], evidence: tuple[str, ...]):
    """``(actions, observations, latent)`` among the kept variables: root evidence, other evidence,
    the rest (see the module docstring)."""
    actions = tuple(n for n in keep if n in evidence and not net.parents[n])
    observations = tuple(n for n in keep if n in evidence and net.parents[n])
    latent = tuple(n for n in keep if n not in evidence)
    return actions, observations, latent


def _ddn_variables(net: StaticNetwork, suffix: str, latent: tuple[str, ...], actions: tuple[str, ...],
                   observations: tuple[str, ...]) -> list[Variable]:
    """The DDN's variables: the latent ones' twins (``name + suffix``) and t+1 copies, the actions
    and the observations."""
    variables = [_variable(n + suffix, net.values[n], "state") for n in latent]
    variables += [_variable(n, net.values[n], "state", prev=n + suffix) for n in latent]
    variables += [_variable(n, net.values[n], "action") for n in actions]
    variables += [_variable(n, net.values[n], "observation") for n in observations]
    return variables


def _constant_observation(net: StaticNetwork, latent: tuple[str, ...]) -> tuple[Variable, tuple[str], np.ndarray]:
    """``(variable, parents, CPT)`` of the constant observation that stands in for S_e: a child of
    the latent variable with the fewest values (the first such), always its first value."""
    anchor = min(latent, key=lambda n: (net.card(n), latent.index(n)))
    variable = Variable(CONSTANT_OBSERVATION, ("e", "not-e"), "observation")
    return variable, (anchor,), np.tile([1.0, 0.0], (net.card(anchor), 1))


def _build(net: StaticNetwork, targets: tuple[str, ...], evidence: tuple[str, ...]) -> OneSlice:
    keep = net.ancestral([*targets, *evidence])
    actions, observations, latent = _roles(net, keep, evidence)
    _check_size(net, latent, targets, evidence)
    variables = _ddn_variables(net, _twin_suffix(net), latent, actions, observations)
    parents = {n: net.parents[n] for n in latent + observations}
    cpts = {n: net.cpts[n] for n in latent + observations}
    if not observations:  # a constant observation stands in for S_e (see the module docstring)
        constant, parents[CONSTANT_OBSERVATION], cpts[CONSTANT_OBSERVATION] = _constant_observation(net, latent)
        variables.append(constant)
        observations = (CONSTANT_OBSERVATION,)
    label = f"{net.name}[{','.join(targets)}|{','.join(evidence)}]"
    ddn = DynamicDecisionNetwork(variables, parents, cpts, name=label, discount=1.0)
    compiled = tuple(n for n in ddn.topological_order if n in latent or n in observations)
    return OneSlice(net, ddn, targets, evidence, latent, actions, observations, compiled)


def one_slice(net: StaticNetwork, targets: Iterable[str], evidence: Iterable[str]) -> OneSlice:
    """The (cached) :class:`OneSlice` of ``targets`` given evidence on the variables ``evidence``
    (names only: one conversion serves every evidence value). Names must be checked already
    (:func:`qbrl.bn.inference.check_query`)."""
    targets = tuple(targets)
    names = set(evidence)
    ordered = tuple(n for n in net.variables if n in names)
    return _CACHE.get(net, ("one_slice", targets, ordered), lambda: _build(net, targets, ordered))
