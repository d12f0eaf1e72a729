"""Experiment tooling. Sweeps: ``tools.cells`` (what to run: tasks, per-task overrides, commands) and
``tools.sweep`` (how: shards, skip-finished, worker pool, Ray). Results: ``tools.runs`` (reading run
directories), ``tools.stats`` (rliable intervals), ``tools.tables`` (grouping and rendering),
``tools.paper_tables`` (the paper's tables and figures) and ``tools.aggregate`` (their command line).
Also ``tools.mechanism``, ``tools.plot_maps``, ``tools.progress``, ``tools.export_runs``."""
