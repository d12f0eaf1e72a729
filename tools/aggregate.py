"""Average run directories over seeds into the paper's tables and figures (Markdown, CSV, PNG).

    python -m tools.aggregate exp/table1_paper exp/table3_paper --out_dir=results/paper --table=table1,table3
    python -m tools.aggregate exp --out_dir=results/all --table=all

Every run directory under the roots is read once into one DataFrame (``tools.frame``); each table declared in
``tools.tables`` (``--table``, comma-separated, or ``all``) is rendered by ``tools.render`` into ``<name>.md``,
``<name>.csv`` and its PNG, beside ``runs.csv`` (every group of seeds and its scores).
"""

import os
import shlex
import sys

from tools import render
from tools.frame import group_runs, load_frame, score_runs
from tools.runs import find_run_dirs
from tools.tables import NAMES, TABLES
from utils.flag_defs import SEED_MAX, arg_type
from utils.validation import OneLineArgumentParser, run_cli


def parse_tables(values):
    names = [n.strip() for v in values for n in v.split(',') if n.strip()]
    unknown = sorted(set(names) - set(NAMES) - {'all'})
    if unknown:
        raise SystemExit(f'error: unknown --table {unknown}; choose from {", ".join(NAMES)} or all')
    return NAMES if not names or 'all' in names else names


def parse_seeds(text):
    """'0,2' -> (0, 2); '' -> None (every seed)."""
    try:
        return tuple(int(t) for t in text.split(',') if t.strip()) or None
    except ValueError:
        raise SystemExit(f'error: --seeds must be comma-separated integers, e.g. --seeds=0,1 (got {text!r})')


def make_parser():
    """The command line, each checked argument with its bounds (``arg_type``: argparse refuses a value outside)."""
    parser = OneLineArgumentParser(prog='python -m tools.aggregate', description=__doc__.split('\n\n')[0])
    parser.add_argument('roots', nargs='+', help='directories searched recursively for run directories',
                        type=arg_type('existing_dir', fix='directories that hold run directories, e.g. '
                                      'results/cpu/runs/table1_cpu'))
    parser.add_argument('--out_dir', required=True, type=arg_type('writable_dir'),
                        help='where the tables and figures go (e.g. results/NAME)')
    parser.add_argument('--table', action='append', default=[],
                        help=f'comma-separated, from {", ".join(NAMES)}, or all (default: all)')
    parser.add_argument('--seeds', default='', help='comma-separated seeds to keep (default: all), e.g. 0 to '
                        'compare a sweep still in progress at equal seeds')
    parser.add_argument('--reps', type=arg_type('integer', low=100, fix='the default is 10000'),
                        default=render.stats.REPS, help='bootstrap resamples per interval (default %(default)s; '
                        "rliable's own default is 50000)")
    parser.add_argument('--bootstrap_seed', type=arg_type('integer', low=0, high=SEED_MAX), default=0,
                        help='seed of the bootstrap resamples')
    return parser


def write_runs_csv(groups, out_dir, command):
    """``runs.csv``: a row per group of seeds (task, agent, setting) with its seeds, scores, mean and std."""
    joined = lambda values, f=str: [' '.join(map(f, v)) for v in values]  # noqa: E731
    table = groups.assign(seeds=joined(groups.seeds), scores=joined(groups.scores, render.num),
                          mean=list(map(render.num, groups['mean'])), std=list(map(render.num, groups['std'])),
                          rules=joined(map(sorted, map(set, groups.rules))),
                          key=list(map(render.task_key, groups.task)))
    render.write_csv(os.path.join(out_dir, 'runs.csv'), [f'command: {command}'], table.sort_values(
        ['key', 'agent', 'setting'], kind='stable')[['task', 'agent', 'preset', 'setting', 'high', 'low_dataset', 'low',
                                                     'ratio', 'train_steps', 'eval_episodes', 'n', 'mean', 'std',
                                                     'rules', 'seeds', 'scores']])


def build(frame, names, out_dir, command, by_folder=False):
    """Every named table into ``out_dir``; ``by_folder``: each from its declared run folders and seeds only."""
    os.makedirs(out_dir, exist_ok=True)
    scored = score_runs(frame)  # each run scored once; a table by folder groups its own share of them
    everything = group_runs(scored)
    write_runs_csv(everything, out_dir, command)
    for decl in (t for t in TABLES if t.name in names):
        mine = lambda t: t.root.isin(decl.runs) & (t.seed.isin(decl.seeds) if decl.seeds else True)  # noqa: E731
        part = frame[mine(frame)] if by_folder else frame
        groups = group_runs(scored[mine(scored)]) if by_folder else everything
        render.Build(decl, groups, part, out_dir, command).write()
    return everything


def main(argv=None):
    argv = sys.argv[1:] if argv is None else list(argv)
    args = make_parser().parse_args(argv)
    render.BOOTSTRAP.update(reps=args.reps, seed=args.bootstrap_seed)
    names = parse_tables(args.table)
    frame = load_frame(find_run_dirs(args.roots), parse_seeds(args.seeds))
    groups = build(frame, names, args.out_dir, shlex.join(['python', '-m', 'tools.aggregate', *argv]))
    bad = frame[frame.status != 'finished'].path.nunique()
    print(f'{frame.path.nunique()} runs ({bad} unfinished or missing), {len(groups)} groups; wrote {", ".join(names)} '
          f'to {args.out_dir}')
    return groups


if __name__ == '__main__':
    run_cli(main)
