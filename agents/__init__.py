"""Agent registry: ``config.agent_name`` -> agent class (as in OGBench's ``impls/agents``)."""

from agents.dream_hiql import DreamHIQLAgent
from agents.crl import CRLAgent
from agents.gcbc import GCBCAgent
from agents.gciql import GCIQLAgent
from agents.gcivl import GCIVLAgent
from agents.hiql import HIQLAgent
from agents.qrl import QRLAgent

agents = dict(
    hiql=HIQLAgent,
    gcbc=GCBCAgent,
    gcivl=GCIVLAgent,
    gciql=GCIQLAgent,
    qrl=QRLAgent,
    crl=CRLAgent,
    dream_hiql=DreamHIQLAgent,
)


def checked_agent_class(config, agent_file):
    """The registered class of ``config.agent_name``, once its ``check_config`` accepts the entries; otherwise
    a one-line ValueError naming the fix."""
    if config.get('agent_name') not in agents:
        raise ValueError(f"Agent config {agent_file} names agent_name={config.get('agent_name')!r}, "
                         f'which is not registered in agents/__init__.py ({sorted(agents)}).')
    agents[config.agent_name].check_config(config)
    return agents[config.agent_name]
