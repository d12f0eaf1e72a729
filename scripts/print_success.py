"""Print the final evaluation of one or more run directories side by side.

    python scripts/print_success.py exp/quickstart/RUN_A exp/quickstart/RUN_B ... \
        [--seeds=results/quickstart/runs/GROUP] [--committed=TASK]

Each column is a run (its label is the run directory's name, or ``label=dir``); rows are the
evaluation tasks and the overall success rate at the run's last evaluation step. ``--seeds=DIR``
then prints, seed by seed, the overall success of the quickstart's three arms (run directories
``hiql_dhigh_sdN``, ``hiql_merged_sdN``, ``dreamhiql_sdN``) in DIR, e.g. the committed runs of the
default setting, and in how many seeds the merged data is below each of the other two arms.
``--committed=TASK`` prints what the committed CPU-preset results (``results/cpu/table3.csv``) say about
TASK: each arm's mean with its interval, and the probabilities of improvement.
"""

import csv
import os
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)

from utils.log_utils import read_csv  # noqa: E402

TABLE3 = os.path.join(ROOT, 'results', 'cpu', 'table3.csv')
ARMS = (('HIQL on D_high', 'HIQL(D_high)'), ('HIQL merged', 'HIQL(merged)'), ('DreamHIQL', 'DreamHIQL'))
QUICKSTART_ARMS = (('hiql_dhigh', 'HIQL(D_high)'), ('hiql_merged', 'HIQL(merged)'), ('dreamhiql', 'DreamHIQL'))


def final_eval(run_dir):
    path = os.path.join(run_dir, 'eval.csv')
    if not os.path.exists(path):
        raise SystemExit(f'error: {path} does not exist (did the run finish?)')
    return read_csv(path)[-1]


def print_runs(columns):
    tasks = sorted(k for k in columns[0][1] if k.endswith('_success') and 'overall' not in k)
    width = max(12, *(len(label) for label, _ in columns))
    print(f"{'task':<10}" + ''.join(f'{label:>{width + 2}}' for label, _ in columns))
    for key in tasks + ['evaluation/overall_success']:
        name = key.split('/')[1].replace('_success', '')
        print(f'{name:<10}' + ''.join(f'{100 * row[key]:>{width + 1}.1f}%' for _, row in columns))
    print(f"{'step':<10}" + ''.join(f"{row['step']:>{width + 2}}" for _, row in columns))


def seed_scores(runs_dir):
    """{seed: {arm label: final overall success in %}} of the quickstart run directories in ``runs_dir``;
    only seeds that have all three arms."""
    scores = {}
    if not os.path.isdir(runs_dir):
        return scores
    for name in sorted(os.listdir(runs_dir)):
        for prefix, label in QUICKSTART_ARMS:
            tail = name[len(prefix) + 3:]
            if name.startswith(prefix + '_sd') and tail.isdigit():
                scores.setdefault(int(tail), {})[label] = 100 * final_eval(os.path.join(runs_dir, name))[
                    'evaluation/overall_success']
    return {seed: arms for seed, arms in sorted(scores.items()) if len(arms) == len(QUICKSTART_ARMS)}


def seed_lines(runs_dir):
    """The per-seed table of :func:`seed_scores` and how often the merged data is below each other arm."""
    scores = seed_scores(runs_dir)
    if not scores:
        return [f'{runs_dir} holds no complete seed (hiql_dhigh_sdN, hiql_merged_sdN, dreamhiql_sdN).']
    labels = [label for _, label in QUICKSTART_ARMS]
    lines = [f"{'seed':<6}" + ''.join(f'{label:>15}' for label in labels)]
    lines += [f'{seed:<6}' + ''.join(f'{arms[label]:>14.1f}%' for label in labels) for seed, arms in scores.items()]
    merged, n = 'HIQL(merged)', len(scores)
    below = {other: sum(arms[merged] < arms[other] for arms in scores.values()) for other in ('HIQL(D_high)', 'DreamHIQL')}
    lines += [f'{merged} below {other} in {k} of {n} seeds.' for other, k in below.items()]
    if all(k == n for k in below.values()):
        lines.append('At this setting every seed shows the separation: merging the noisy data hurts HIQL, '
                     'and DreamHIQL on the same data is above the merged run.')
    else:
        lines.append('At this setting the arms are not separated across seeds: the table above is a '
                     'demonstration of the pipeline, not a ranking. The CPU-preset result below is the comparison.')
    return lines


def committed_lines(task, table_path=TABLE3):
    """Lines saying what the committed CPU-preset Table 3 holds for ``task`` (none if it has no row)."""
    with open(table_path, newline='') as f:
        rows = [r for r in csv.DictReader(line for line in f if not line.startswith('#')) if r['task'] == task]
    cells = {r['arm']: r for r in rows if r['kind'] == 'cell' and r['mean']}
    if not cells:
        return []
    text = [f"{label} {float(cells[arm]['mean']):.1f} [{float(cells[arm]['lo']):.1f}, {float(cells[arm]['hi']):.1f}] "
            f"(n={cells[arm]['n']})" for arm, label in ARMS if arm in cells]
    lines = [f'Committed CPU-preset result on {task} (50k updates, 2x256 MLPs, batch 256; '
             f'{os.path.relpath(table_path, ROOT)}): ' + ', '.join(text) + '.']
    return lines + [f"  P({r['arm']} > {r['versus']}) = {float(r['point']):.2f} [{float(r['lo']):.2f}, "
                    f"{float(r['hi']):.2f}]" for r in rows if r['kind'] == 'improvement']


def main(args):
    committed = [a.split('=', 1)[1] for a in args if a.startswith('--committed=')]
    seeds = [a.split('=', 1)[1] for a in args if a.startswith('--seeds=')]
    args = [a for a in args if not a.startswith(('--committed=', '--seeds='))]
    if not args:
        raise SystemExit(__doc__)
    columns = []
    for arg in args:
        label, _, run_dir = arg.rpartition('=') if '=' in arg else (os.path.basename(arg.rstrip('/')), '', arg)
        columns.append((label, final_eval(run_dir)))
    print_runs(columns)
    for runs_dir in seeds:
        print(f'\nThe same setting at the seeds committed in {os.path.relpath(runs_dir, ROOT)} '
              '(final overall success):')
        print('\n'.join(seed_lines(runs_dir)))
    for task in committed:
        lines = committed_lines(task)
        print('\n' + '\n'.join(lines) if lines else f'\n{task} has no committed CPU-preset result.')


if __name__ == '__main__':
    main(sys.argv[1:])
