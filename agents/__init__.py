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
