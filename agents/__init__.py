"""Agent registry: ``config.agent_name`` -> agent class (as in OGBench's ``impls/agents``)."""

from agents.hiql import HIQLAgent

agents = dict(
    hiql=HIQLAgent,
)
