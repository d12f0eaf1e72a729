"""What an experiment runs: its cells (seed x task x variant) and the ``main.py`` command of each.

``tools.sweep`` decides how and where the cells run (shards, skip-finished, worker pool, Ray);
this module says what they are, so the same rules serve the sweep scripts, ``scripts/hyperparameters.sh``
(checked against the table here by ``tests/test_sweep_cells.py``) and the dataset step of
``scripts/sweeps/cpu_results.sh``.

A cell is (seed, task, variant). A variant is ``[group=NAME] VARIANT ARG...`` (``--cell`` of
``tools.sweep``): ``VARIANT`` names the run, ``ARG...`` are ``main.py`` flags in which ``{task}``
(the dataset name), ``{noisy}`` (the noisy dataset of that maze: ``<body>maze-<maze>-navigate_noise<sigma>-v0``,
the data layer's ``envs.env_utils.suboptimal_dataset_name``: sigma 30 for point, 2 for ant and
humanoid), ``{env}``, ``{body}`` and ``{maze}`` are filled in. ``group=table1`` files the cell under
another experiment's run group, so experiments that share a configuration (Table 3 and Figs. 4-5
reuse Table 1's HIQL and DreamHIQL runs) train it once.

What every command gets besides the variant's own flags (the one place these rules live):

* OGBench's per-task overrides (OGBench's ``impls/hyperparameters.sh``, the same as
  ``scripts/hyperparameters.sh``), from the agent file and the task: alpha per agent and body,
  ``discount=0.995`` on giant and humanoid mazes, ``subgoal_steps=100`` for HIQL/DreamHIQL on
  humanoid mazes; GCBC gets none; DreamHIQL takes HIQL's. A key the variant sets itself wins;
* the scale: ``paper`` adds ``--eval_episodes=50`` (OGBench's benchmark commands; 1M updates);
  ``cpu`` adds ``--preset=cpu`` (utils/presets.py: batch 256, 2x256 MLPs, 50k updates, 50 episodes);
* ``--seed``, ``--save_dir``, ``--run_group=<experiment>_<scale>``, the deterministic
  ``--run_name=<task>__<variant>__sd<seed>``, ``--progress=False``, then the extra arguments.

Cells are enumerated seed-major (all tasks and variants of seed 0 first, so a partial sweep already
fills every cell) and numbered from 0.

Dataset names follow ``envs.env_utils`` (names only, standard library), so the sweep and the data
layer cannot disagree on which file a cell reads.
"""

import dataclasses
import os
import re
import shlex

from envs.env_utils import SUBOPTIMAL_NOISE, env_name_from_dataset, suboptimal_dataset_name

SCALES = ('paper', 'cpu', 'cpu_long')
DEFAULT_SEEDS = dict(paper='0 1 2 3 4 5 6 7', cpu='0 1 2', cpu_long='0 1 2')  # the paper: 8 seeds per cell
SCALE_ARGS = dict(paper=['--eval_episodes=50'], cpu=['--preset=cpu'], cpu_long=['--preset=cpu_long'])

# OGBench's per-task overrides for navigate datasets (OGBench's impls/hyperparameters.sh).
ALPHA = dict(
    gcivl=dict(point=10.0, ant=10.0, humanoid=10.0),
    gciql=dict(point=0.003, ant=0.3, humanoid=0.1),
    qrl=dict(point=0.0003, ant=0.003, humanoid=0.001),
    crl=dict(point=0.03, ant=0.1, humanoid=0.1),
)
HIERARCHICAL = ('hiql', 'dream_hiql')
_VARIANT_RE = re.compile(r'^[A-Za-z0-9][A-Za-z0-9_.+-]*$')


# --- tasks and their dataset names ------------------------------------------------------------------
def parse_task(task):
    """'antmaze-large-navigate-v0' -> (body 'ant', maze 'large', type 'navigate', env 'antmaze-large-v0')."""
    parts = task.split('-')
    if len(parts) != 4 or not parts[0].endswith('maze') or not parts[3].startswith('v'):
        raise ValueError(f'task {task!r} is not <body>maze-<maze>-<type>-v<N> (e.g. antmaze-large-navigate-v0)')
    body = parts[0][:-len('maze')]
    return body, parts[1], parts[2], env_name_from_dataset(task)


def normalize_task(task):
    """Allow the shorthand 'antmaze-large' for 'antmaze-large-navigate-v0'."""
    return f'{task}-navigate-v0' if task.count('-') == 1 else task


def noisy_dataset(task):
    """The noisy D_low of a task's maze: antmaze-large-navigate-v0 -> antmaze-large-navigate_noise2-v0."""
    body = parse_task(task)[0]
    name = suboptimal_dataset_name(task)
    if name is None:
        known = sorted(b.removesuffix('maze') for b in SUBOPTIMAL_NOISE)
        raise ValueError(f'no D_low noise level for body {body!r} (known: {known})')
    return name


# --- OGBench's per-task overrides ---------------------------------------------------------------------
def agent_of(args):
    """The agent file's stem in ``--agent=agents/X.py`` (main.py's default is HIQL)."""
    for a in args:
        if a.startswith('--agent='):
            return os.path.splitext(os.path.basename(a.split('=', 1)[1]))[0]
    return 'hiql'


def task_overrides(agent, task):
    """OGBench's per-task ``--agent.KEY=VALUE`` flags for ``agent`` on ``task`` (navigate datasets)."""
    body, maze, dataset_type, _ = parse_task(task)
    if agent == 'gcbc' or dataset_type != 'navigate':
        return []  # GCBC never gets overrides; other dataset types are not part of these experiments
    out = []
    if agent in ALPHA:
        out.append(f'--agent.alpha={ALPHA[agent][body]:g}')
    elif agent in HIERARCHICAL:
        out += ['--agent.high_alpha=3.0', '--agent.low_alpha=3.0']
    if maze == 'giant' or body == 'humanoid':
        out.append('--agent.discount=0.995')
    if agent in HIERARCHICAL and body == 'humanoid':
        out.append('--agent.subgoal_steps=100')
    return out


def _flag_key(arg):
    return arg.split('=', 1)[0] if arg.startswith('--') else None


# --- variants, cells and their commands ---------------------------------------------------------------
@dataclasses.dataclass
class Variant:
    name: str
    args: list
    group: str = None  # another experiment whose run group holds this cell (None: this experiment)


def parse_cell(spec):
    """``[group=NAME] VARIANT ARG...`` -> :class:`Variant`."""
    tokens = shlex.split(spec)
    group = None
    while tokens and re.match(r'^group=\w+$', tokens[0]):
        group = tokens.pop(0).split('=', 1)[1]
    if not tokens:
        raise ValueError(f'--cell {spec!r} has no variant name')
    name, args = tokens[0], tokens[1:]
    if not _VARIANT_RE.match(name) or '__' in name:
        raise ValueError(f'variant name {name!r}: use letters, digits, _ . + - and no "__" (it separates '
                         'the parts of a run name)')
    return Variant(name, args, group)


@dataclasses.dataclass
class Cell:
    index: int
    seed: int
    task: str
    variant: str
    run_group: str
    run_name: str
    run_dir: str
    cmd: list  # the main.py command, without --overwrite

    def log_path(self):
        return os.path.join(os.path.dirname(self.run_dir), '_logs', f'{self.run_name}.log')


def fill(arg, task):
    """``arg`` with its placeholders ({task} {noisy} {env} {body} {maze}) filled in for ``task``."""
    body, maze, _, env = parse_task(task)
    values = dict(task=task, body=body, maze=maze, env=env)
    if '{noisy}' in arg:
        values['noisy'] = noisy_dataset(task)
    try:
        return arg.format(**values)
    except (KeyError, IndexError) as e:
        raise ValueError(f'unknown placeholder {e} in {arg!r}; known: {{task}} {{noisy}} {{env}} {{body}} {{maze}}')


def build_command(python, variant, task, seed, scale, save_dir, run_group, run_name, extra_args):
    """The ``main.py`` command of one cell (a list): the variant's flags, then the overrides and the
    scale's flags it does not set itself, then the run's identity and ``extra_args``."""
    args = [fill(a, task) for a in variant.args]
    given = {_flag_key(a) for a in args + list(extra_args)}
    overrides = [a for a in task_overrides(agent_of(args), task) if _flag_key(a) not in given]
    scale_args = [a for a in SCALE_ARGS[scale] if _flag_key(a) not in given]
    return [python, 'main.py', f'--env_name={task}', *args, *overrides, *scale_args, f'--seed={seed}',
            f'--save_dir={save_dir}', f'--run_group={run_group}', f'--run_name={run_name}', '--progress=False',
            *extra_args]


def enumerate_cells(experiment, variants, tasks, seeds, scale, save_dir='exp', python='python', extra_args=()):
    """Every cell of the experiment in order: seed-major, then task, then variant."""
    if scale not in SCALES:
        raise ValueError(f'SCALE must be one of {SCALES} (got {scale!r})')
    cells = []
    for seed in seeds:
        for task in tasks:
            for variant in variants:
                run_group = f'{variant.group or experiment}_{scale}'
                run_name = f'{task}__{variant.name}__sd{seed}'
                cmd = build_command(python, variant, task, seed, scale, save_dir, run_group, run_name, extra_args)
                cells.append(Cell(len(cells), int(seed), task, variant.name, run_group, run_name,
                                  os.path.join(save_dir, run_group, run_name), cmd))
    names = [c.run_dir for c in cells]
    if len(set(names)) != len(names):
        raise ValueError('two cells map to the same run directory: variant names must be unique')
    return cells
