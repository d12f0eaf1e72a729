"""Experiment tooling. Sweeps: ``tools.cells`` (what to run: tasks, per-task overrides, commands) and
``tools.sweep`` (how: shards, skip-finished, worker pool, Ray). Results: ``tools.runs`` (reading run
directories), ``tools.stats`` (rliable intervals), ``tools.tables`` (the runs as a DataFrame, grouping, rendering),
``tools.paper_tables`` (each paper table's layout; the published numbers in ``published.json``, the captions in
``captions.txt``), ``tools.aggregate`` (their command line) and ``tools.rebuild`` (results/cpu rebuilt from its
committed runs). Also ``tools.mechanism``, ``tools.plot_maps``, ``tools.progress``, ``tools.export_runs``."""
