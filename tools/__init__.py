"""Tools around main.py: sweeps (``tools.cells``, ``tools.sweep``, ``tools.progress``) and the results layer.

The results layer: ``tools.runs`` (run directories, finished or not), ``tools.frame`` (every run as rows of one
pandas DataFrame, scored and grouped by seed), ``tools.tables`` (each table declared as data, the published
numbers in ``published.json``, the captions in ``captions.txt``), ``tools.render`` (one renderer: Markdown, CSV,
figures), ``tools.stats`` (rliable's intervals and P(X > Y), the exact Mann-Whitney p), ``tools.aggregate`` (the
command line), ``tools.rebuild`` (results/cpu from its committed runs), ``tools.number_check`` (the check that every
number survives a rebuild), ``tools.mechanism``, ``tools.export_runs``, ``tools.sync_readme``. Also
``tools.plot_maps``, ``tools.render_run``, ``tools.flag_docs``, ``tools.doc_links``."""
