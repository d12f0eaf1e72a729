"""DreamHIQL's logged mechanism metrics over seeds: what R(s) and the mixed value did during training.

    python -m tools.mechanism RUN_DIR [RUN_DIR ...] [--steps=1000,10000,25000,50000] [--out=FILE.md]
    python -m tools.mechanism RUN_DIR [RUN_DIR ...] --final=r_high   # one number: the mean at the last step

Prints one Markdown table of each run's ``train.csv`` metrics (``agents/dream_hiql.py``): at each requested step
(the closest step every run logged) the mean ± std over runs (ddof=0) of R on D_high and D_low states, the
explore share of the low-level advantage, the advantages and the values. Unfinished runs are left out and named.
"""

import os
import sys

import numpy as np

from tools.runs import read_train_log, run_status
from tools.tables import md_table
from utils.files import write_text_atomic
from utils.validation import OneLineArgumentParser

METRICS = (  # (train.csv column, table header)
    ('training/novelty/r_high', 'R on D_high states'),
    ('training/novelty/r_low', 'R on D_low states'),
    ('training/low_actor/explore_share', 'explore share of low-level advantage'),
    ('training/low_actor/adv_exploit', 'mean advantage, V_exploit'),
    ('training/low_actor/adv_mix', 'mean advantage, V_mix'),
    ('training/low_actor/v_exploit_mean', 'mean V_exploit'),
    ('training/low_actor/v_explore_mean', 'mean V_explore'),
    ('training/low_actor/in_warmup', 'in warm-up'),
)
DEFAULT_STEPS = (1000, 10000, 25000, 50000)


def shared_logs(run_dirs, logs=None):
    """(each run's train.csv as {step: row}, the steps every run logged); ``logs``: those already read. An
    error when a run has no DreamHIQL metrics or the runs share no step."""
    if not run_dirs:
        raise SystemExit('error: no finished run directory to read')
    logs = [read_train_log(d) for d in run_dirs] if logs is None else logs
    for run_dir, log in zip(run_dirs, logs):
        path = os.path.join(run_dir, 'train.csv')
        if not log and not os.path.exists(path):
            raise SystemExit(f'error: {path} does not exist (is {run_dir} a run directory of main.py?)')
        if not log or METRICS[0][0] not in next(iter(log.values())):
            raise SystemExit(f'error: {path} has no {METRICS[0][0]} column (only DreamHIQL runs log these metrics)')
    common = set.intersection(*(set(log) for log in logs))
    if not common:
        raise SystemExit('error: the runs share no logged step')
    return logs, common


def values_at(logs, step, column):
    """The runs' values of ``column`` at ``step`` (a run that did not log it is left out)."""
    return [float(log[step][column]) for log in logs if log[step].get(column) not in (None, '')]


def mechanism_table(run_dirs, steps=DEFAULT_STEPS):
    """Markdown table (str) of the metrics at ``steps``, mean ± std over ``run_dirs``."""
    logs, common = shared_logs(run_dirs)
    rows = []
    for step in sorted({min(common, key=lambda c: (abs(c - s), c)) for s in steps}):  # closest common step
        cells = [str(step)]
        for values in (values_at(logs, step, column) for column, _ in METRICS):
            if len(values) > 1:
                cells.append(f'{np.mean(values):.3g} ± {np.std(values):.2g}')
            else:
                cells.append(f'{values[0]:.3g}' if values else '-')
        rows.append(cells)
    return md_table(['step'] + [name for _, name in METRICS], rows) + '\n'


def main(argv=None):
    parser = OneLineArgumentParser(prog='python -m tools.mechanism', description=__doc__.split('\n\n')[0])
    parser.add_argument('run_dirs', nargs='+', help='DreamHIQL run directories (each with train.csv)')
    parser.add_argument('--steps', default=','.join(map(str, DEFAULT_STEPS)),
                        help='comma-separated training steps (the closest logged step is used)')
    parser.add_argument('--out', default=None, help='also write the table to this Markdown file')
    parser.add_argument('--final', default=None, choices=[c.rsplit('/', 1)[1] for c, _ in METRICS],
                        help='print only this metric\'s mean over the runs at their last common step, 3 decimals '
                             '(e.g. r_high: the constant of the novelty=constant ablation)')
    args = parser.parse_args(sys.argv[1:] if argv is None else argv)
    try:
        steps = [int(s) for s in args.steps.split(',') if s.strip()]
    except ValueError:
        raise SystemExit(f'error: --steps={args.steps!r} is not a comma-separated list of integers')
    left_out = [d for d in args.run_dirs if run_status(d) not in ('finished', 'absent')]
    used = [d for d in args.run_dirs if d not in left_out]
    if args.final:
        if left_out:
            raise SystemExit(f'error: not finished: {", ".join(left_out)} (--final reads finished runs only)')
        column = next(c for c, _ in METRICS if c.endswith('/' + args.final))
        logs, common = shared_logs(used)
        values = values_at(logs, max(common), column)
        if not values:
            raise SystemExit(f'error: no run logged {column}')
        print(f'{np.mean(values):.3f}')
        return f'{np.mean(values):.3f}'
    text = f'{len(used)} run(s), mean ± std over runs:\n\n' + mechanism_table(used, steps)
    if left_out:
        text += f'\nLeft out (not finished): {", ".join(left_out)}\n'
    print(text, end='')
    if args.out:
        write_text_atomic(args.out, text)
    return text


if __name__ == '__main__':
    main()
