"""Print the final evaluation of one or more run directories side by side.

    python scripts/print_success.py exp/quickstart/RUN_A exp/quickstart/RUN_B ...

Each column is a run (its label is the run directory's name, or ``label=dir``); rows are the
evaluation tasks and the overall success rate at the run's last evaluation step.
"""

import os
import sys

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from utils.log_utils import read_csv  # noqa: E402


def final_eval(run_dir):
    path = os.path.join(run_dir, 'eval.csv')
    if not os.path.exists(path):
        raise SystemExit(f'error: {path} does not exist (did the run finish?)')
    return read_csv(path)[-1]


def main(args):
    if not args:
        raise SystemExit(__doc__)
    columns = []
    for arg in args:
        label, _, run_dir = arg.rpartition('=') if '=' in arg else (os.path.basename(arg.rstrip('/')), '', arg)
        columns.append((label, final_eval(run_dir)))
    tasks = sorted(k for k in columns[0][1] if k.endswith('_success') and 'overall' not in k)
    width = max(12, *(len(label) for label, _ in columns))
    print(f"{'task':<10}" + ''.join(f'{label:>{width + 2}}' for label, _ in columns))
    for key in tasks + ['evaluation/overall_success']:
        name = key.split('/')[1].replace('_success', '')
        print(f'{name:<10}' + ''.join(f'{100 * row[key]:>{width + 1}.1f}%' for _, row in columns))
    print(f"{'step':<10}" + ''.join(f"{row['step']:>{width + 2}}" for _, row in columns))


if __name__ == '__main__':
    main(sys.argv[1:])
