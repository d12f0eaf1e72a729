"""Copy the small files of run directories (flags.json, train.csv, eval.csv, environment.json) into a results
folder, or committed runs back into a sweep's layout (so that the sweep skips them).

    python -m tools.export_runs ~/dreamhiql_runs/sweeps/table1_cpu --to=results/cpu/runs --match=pointmaze-large
    python -m tools.export_runs results/cpu/runs/table1_cpu --to=~/dreamhiql_runs/sweeps --finished_only --keep_existing

Each run directory under a root goes to ``DEST/<its path relative to the root's parent>/`` (checkpoints stay
behind), each file written atomically; ``--keep_existing`` leaves every existing destination alone.
"""

import argparse
import os

from tools.runs import find_run_dirs, run_status
from utils.files import copy_file

RUN_FILES = ('flags.json', 'train.csv', 'eval.csv', 'environment.json')  # the last only where written


def export_runs(roots, dest, match=None, finished_only=False, keep_existing=False):
    """Copy RUN_FILES of every run dir under ``roots`` whose path contains ``match``; returns the copies, sorted."""
    written = []
    for root in roots:
        base = os.path.dirname(os.path.normpath(os.path.abspath(root)))
        for run_dir in find_run_dirs([root]):
            rel = os.path.relpath(os.path.abspath(run_dir), base)
            target = os.path.join(os.path.expanduser(dest), rel)
            if not ((match and match not in rel) or (finished_only and run_status(run_dir) != 'finished')
                    or (keep_existing and os.path.exists(target))):
                os.makedirs(target, exist_ok=True)
                for name in (n for n in RUN_FILES if os.path.exists(os.path.join(run_dir, n))):
                    copy_file(os.path.join(run_dir, name), os.path.join(target, name))
                written.append(target)
    return sorted(written)


def main(argv=None):
    parser = argparse.ArgumentParser(prog='python -m tools.export_runs', description=__doc__.split('\n\n')[0])
    parser.add_argument('roots', nargs='+', help='directories searched recursively for run directories')
    parser.add_argument('--to', required=True, help='destination folder, e.g. results/NAME/runs')
    parser.add_argument('--match', default=None, help='only runs whose relative path contains this text')
    parser.add_argument('--finished_only', action='store_true', help='leave out unfinished, missing and broken runs')
    parser.add_argument('--keep_existing', action='store_true', help='skip runs whose destination directory exists')
    args = parser.parse_args(argv)
    try:
        written = export_runs(args.roots, args.to, args.match, args.finished_only, args.keep_existing)
    except FileNotFoundError as e:
        raise SystemExit(f'error: {e}')
    print(f'copied {len(written)} run directories to {args.to}')
    return written


if __name__ == '__main__':
    main()
