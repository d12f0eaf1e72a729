"""Average run directories over seeds into the paper's tables and figures (Markdown, CSV, PNG).

    python -m tools.aggregate exp/table1_paper exp/table3_paper --out_dir=results/paper --table=table1,table3
    python -m tools.aggregate exp --out_dir=results/all --table=all

Every directory under the given roots that holds a ``flags.json`` is a run. Runs are grouped by
task (``flags.env_name``), agent (``agent.agent_name``, ``hiql_merged`` for an agent that saw D_high
and D_low merged, i.e. ``data.mode == 'merged'``) and setting. The setting is everything else
that can change a result: the preset, the evaluation protocol, the dataset sizes, the D_low
request (``--suboptimal_transitions`` / ``--suboptimal_ratio`` / ``--suboptimal_seed``) and the
full resolved agent config (``a_plus``, ``warmup_steps``, alphas, ...). Only runs that agree on
all of it, seeds aside, are averaged together; the keys that differ between groups of one
(task, agent, preset) make the group's label (e.g. ``a_plus=0.3``).

Statistics (the OGBench way):

* per seed: the mean overall success of the last three evaluations when the run has at least three
  evaluations after step 1, else its final evaluation (``tools.runs.seed_score``); every table's
  caption says how many runs used each rule;
* per group: the mean and the standard deviation over seeds, with ``ddof=0`` (numpy's default,
  the population std); one run per seed (a second run of the same seed and setting, e.g. the same
  cell in two run groups, is left out and listed under "Notes");
* only finished runs (last evaluation step >= ``flags.train_steps``) are averaged; unfinished runs
  and runs without ``eval.csv`` are listed under "Unfinished or missing runs" in every Markdown file.

Outputs in ``--out_dir``: ``<name>.md`` and ``<name>.csv`` per table or figure (a figure's CSV
holds the plotted numbers), ``<name>.png`` (or one PNG per body / task) per figure, and
``groups.csv`` with every group (``--groups_csv`` names it, or ``--groups_csv=`` leaves it out, so a
figure built into a folder from other roots keeps the folder's ``groups.csv``). Each file records
the command and the git commit that made it: in the Markdown header, and in the CSV as leading ``# `` comment lines (read with
``pandas.read_csv(path, comment='#')`` or :func:`read_table_csv`). Numbers are success rates in %.

Tables and figures (``--table``, comma-separated, or ``all``):

* ``table1``: tasks x agents (GCBC .. HIQL on D_high, DreamHIQL with its defaults), beside each cell
  the paper's Table 1 number and OGBench's published one;
* ``table2``: DreamHIQL warm-up on / off / other lengths x D_low transitions, beside each cell the paper's Table 2,
  and each comparison paired by seed (per-seed differences, t interval, evaluation noise, identical networks);
* ``table3``: HIQL merged / HIQL on D_high only / DreamHIQL per task, beside each cell the paper's Table 3;
* ``fig3``: success vs ``a_plus``; ``figs45``: improvement of DreamHIQL over HIQL-on-D_high vs maze
  size (free cells: medium 26, large 46, giant 86, teleport 45), one PNG per body (the paper's Fig. 4
  is antmaze, Fig. 5 humanoidmaze); ``fig6``: success vs ``--suboptimal_ratio``;
* ``curves``: overall success vs step, mean +- std over seeds, one PNG per task (one panel per agent);
* ``ablation``: DreamHIQL's mechanism switches, one changed at a time, beside its paper settings and
  HIQL on D_high, with the logged R and explore share (``scripts/sweeps/ablation.sh``);
* ``long``: HIQL on D_high vs DreamHIQL on the tasks with ``--preset=cpu_long`` runs (250k updates,
  ``scripts/sweeps/long.sh``), beside their runs at the other presets given: final success, success and the
  difference along training with intervals, R and explore share along training.

Modules: this file is the command line (flags, ``--table`` dispatch, ``groups.csv``);
``tools.tables`` groups the runs, computes each cell's statistics and writes the files;
``tools.paper_tables`` holds the builders of the tables and figures above.
"""

import shlex
import sys

from tools import stats, tables
from tools.paper_tables import BUILDERS, TABLES
from tools.runs import find_run_dirs, load_run
from utils import flag_rules
from utils.environment import checkout_commit
from utils.validation import OneLineArgumentParser, check_args, run_cli


def parse_tables(values):
    names = [n.strip() for v in values for n in v.split(',') if n.strip()]
    if not names or 'all' in names:
        return list(TABLES)
    unknown = sorted(set(names) - set(TABLES))
    if unknown:
        raise SystemExit(f'error: unknown --table {unknown}; choose from {", ".join(TABLES)} or all')
    return names


def parse_seeds(text):
    """'0,2' -> {0, 2}; '' -> None (every seed)."""
    try:
        return {int(t) for t in text.split(',') if t.strip()} or None
    except ValueError:
        raise SystemExit(f'error: --seeds must be comma-separated integers, e.g. --seeds=0,1 (got {text!r})')


def main(argv=None):
    argv = sys.argv[1:] if argv is None else list(argv)
    parser = OneLineArgumentParser(prog='python -m tools.aggregate', description=__doc__.split('\n\n')[0])
    parser.add_argument('roots', nargs='+', help='directories searched recursively for run directories')
    parser.add_argument('--out_dir', required=True, help='where the tables and figures go (e.g. results/NAME)')
    parser.add_argument('--table', action='append', default=[],
                        help=f'comma-separated, from {", ".join(TABLES)}, or all (default: all)')
    parser.add_argument('--groups_csv', default='groups.csv',
                        help='file name in --out_dir for the list of every group; empty: do not write it')
    parser.add_argument('--seeds', default='',
                        help='comma-separated seeds to keep (default: all), e.g. 0 to compare a sweep still in '
                             'progress at equal seeds')
    parser.add_argument('--reps', type=int, default=stats.REPS,
                        help=f'bootstrap resamples per interval (default {stats.REPS}; rliable\'s own default is 50000)')
    parser.add_argument('--bootstrap_seed', type=int, default=0, help='seed of the bootstrap resamples')
    args = parser.parse_args(argv)
    check_args(vars(args), *flag_rules.ENTRY_POINTS['tools/aggregate.py'][1])
    tables.BOOTSTRAP.update(reps=args.reps, seed=args.bootstrap_seed)
    names = parse_tables(args.table)
    seeds = parse_seeds(args.seeds)
    try:
        runs = [load_run(p) for p in find_run_dirs(args.roots)]
    except FileNotFoundError as e:
        raise SystemExit(f'error: {e}')
    if seeds is not None:  # a run without readable flags is kept, so it is still listed as broken
        runs = [r for r in runs if not r.flags or r.flags.get('seed') in seeds]
    command = ' '.join(shlex.quote(a) for a in ['python', '-m', 'tools.aggregate', *argv])
    ctx = tables.Context(command=command, commit=checkout_commit(), runs=runs, groups=tables.build_groups(runs),
                         out_dir=args.out_dir)
    if args.groups_csv:
        tables.write_groups_csv(ctx, args.groups_csv)
    for name in names:
        BUILDERS[name](ctx)
    bad = sum(r.status != 'finished' for r in runs)
    print(f'{len(runs)} runs ({len(runs) - bad} finished, {bad} unfinished or missing), {len(ctx.groups)} groups; '
          f'wrote {", ".join(names)} to {args.out_dir}')
    return ctx


if __name__ == '__main__':
    run_cli(main)
