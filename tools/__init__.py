"""Experiment tooling: the sweep runner (``tools.sweep``) and the result aggregator (``tools.aggregate``)."""
