"""Rebuild every table, figure and ``runs.csv`` of a results folder from the run logs under its ``runs/``.

    python -m tools.rebuild                           # results/cpu from results/cpu/runs (README.md, provenance.md:
                                                      # prose, left alone)
    python -m tools.rebuild /tmp/cpu results/cpu/runs # elsewhere, e.g. to diff against the committed files

Each table reads the run folders and seeds its declaration names (``tools.tables``).
"""

import os
import sys

from tools.aggregate import build
from tools.frame import load_frame
from tools.runs import REPO_ROOT, find_run_dirs
from tools.tables import NAMES

SOURCE = os.path.join(REPO_ROOT, 'results', 'cpu')


def rebuild(out_dir=SOURCE, runs=None, only=None):
    runs = runs or os.path.join(SOURCE if out_dir == SOURCE else out_dir, 'runs')
    frame = load_frame(find_run_dirs([runs]))
    frame['path'] = [os.path.relpath(p, REPO_ROOT) for p in frame.path]  # as committed: results/cpu/runs/...
    return build(frame, only or NAMES, out_dir, 'python -m tools.rebuild', by_folder=True)


if __name__ == '__main__':
    if len(sys.argv) > 3:
        raise SystemExit('usage: python -m tools.rebuild [OUT_DIR [RUNS_DIR]]')
    rebuild(*sys.argv[1:])
