"""Experiments: hidden-state episodes, agents and the paper's comparison protocols.

- :class:`Environment` keeps the hidden state; :func:`run_episode` runs one agent on it and
  returns frozen :class:`StepRecord` s; :func:`run_agents` runs several agents on common seeds.
- :func:`make_agent` / :func:`protocol_agents` build the exact, classical, quantum and emulated
  agents of the samples, budget and emulated protocols.
- :func:`summarize` and :func:`step_rows` turn episodes into tables.
- :class:`Sweep` / :func:`run_sweep` run configurations × runs through any executor into a tidy CSV;
  :func:`make_pool` makes that executor (``make_executor``: its deprecated former name).
"""

from .agents import AGENT_KINDS, PROTOCOLS, Agent, make_agent, protocol_agents
from .environment import Environment
from .episodes import Episode, StepRecord, run_agents, run_episode, run_seeds
from .pools import make_executor, make_pool
from .summary import STEP_COLUMNS, AgentSummary, Estimate, step_rows, summarize
from .sweeps import Sweep, SweepConfig, run_sweep

__all__ = [
    "AGENT_KINDS",
    "PROTOCOLS",
    "Agent",
    "make_agent",
    "protocol_agents",
    "Environment",
    "Episode",
    "StepRecord",
    "run_episode",
    "run_agents",
    "run_seeds",
    "AgentSummary",
    "Estimate",
    "summarize",
    "step_rows",
    "STEP_COLUMNS",
    "Sweep",
    "SweepConfig",
    "make_pool",
    "make_executor",
    "run_sweep",
]
