"""Circuit compiler: DDN queries -> Qiskit circuits (B, S_e, S_0, G^k), with resource accounting.

>>> import qbrl
>>> from qbrl.compile import belief_update_template
>>> tiger = qbrl.load("tiger")
>>> tpl = belief_update_template(tiger, "listen", "hear-door-1")
>>> tpl.layout
Layout(tiger: [0], tiger': [1], hear: [2])
>>> round(tpl.p_evidence(tiger.initial_belief()), 6)
0.5
>>> tpl.amplified(1).cregs[0].name, len(tpl.amplified(1).parameters)
('meas', 1)

See ``docs/compile.md`` for the bit order, the angle formula and the resource numbers.
"""

from .cache import DEFAULT_CACHE, CompileCache
from .layout import Layout, width
from .oracles import amplification_operator, evidence_oracle, zero_reflection
from .resources import Resources, count, resources
from .stateprep import belief_parameter_values, network_layout, pruned_variables, state_preparation
from .targets import DEFAULT_BASIS, as_target, generic_backend, transpile_to
from .template import (
    MEAS,
    BeliefUpdateTemplate,
    ObservationTemplate,
    QueryTemplate,
    RewardTemplate,
    belief_update_template,
    bitarray_ints,
    observation_template,
    reward_template,
)

__all__ = [
    "CompileCache",
    "DEFAULT_CACHE",
    "DEFAULT_BASIS",
    "MEAS",
    "BeliefUpdateTemplate",
    "Layout",
    "ObservationTemplate",
    "QueryTemplate",
    "Resources",
    "RewardTemplate",
    "amplification_operator",
    "as_target",
    "belief_parameter_values",
    "belief_update_template",
    "bitarray_ints",
    "count",
    "evidence_oracle",
    "generic_backend",
    "network_layout",
    "observation_template",
    "pruned_variables",
    "resources",
    "reward_template",
    "state_preparation",
    "transpile_to",
    "width",
    "zero_reflection",
]
