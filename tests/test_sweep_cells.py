"""tools.cells: the cells of an experiment and their main.py commands, and scripts/hyperparameters.sh
against the same per-task override table (no training; the runner itself is tests/test_aggregate.py)."""

import os
import re
import shlex
import subprocess
import sys

import pytest

from tools import cells

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
HYPERPARAMETERS_SH = os.path.join(REPO, 'scripts', 'hyperparameters.sh')
VARIANTS = [cells.parse_cell('hiql --agent=agents/hiql.py'),
            cells.parse_cell('group=table1 dream --agent=agents/dream_hiql.py --suboptimal_dataset_name={noisy}')]
TASKS = ['pointmaze-medium-navigate-v0', 'antmaze-giant-navigate-v0']
SWEEP_ENV = ('SEEDS', 'TASKS', 'SCALE', 'SHARD', 'DRY_RUN', 'WORKERS', 'RAY_ADDRESS', 'SAVE_DIR', 'EXTRA_ARGS',
             'PYTHON', 'UNFINISHED', 'ACTIVE_GRACE_S')


def test_cell_enumeration():
    found = cells.enumerate_cells('table3', VARIANTS, TASKS, [0, 1], 'cpu', save_dir='out', python='py')
    assert len(found) == 8 and [c.index for c in found] == list(range(8))
    assert [(c.seed, c.task, c.variant) for c in found[:4]] == [
        (0, TASKS[0], 'hiql'), (0, TASKS[0], 'dream'), (0, TASKS[1], 'hiql'), (0, TASKS[1], 'dream')]
    assert found[4].seed == 1
    c = found[3]
    assert c.run_group == 'table1_cpu' and found[2].run_group == 'table3_cpu'
    assert c.run_name == 'antmaze-giant-navigate-v0__dream__sd0'
    assert c.run_dir == os.path.join('out', 'table1_cpu', c.run_name)
    assert c.log_path() == os.path.join('out', 'table1_cpu', '_logs', f'{c.run_name}.log')
    assert c.cmd == ['py', 'main.py', '--env_name=antmaze-giant-navigate-v0', '--agent=agents/dream_hiql.py',
                     '--suboptimal_dataset_name=antmaze-giant-navigate_noise2-v0', '--agent.high_alpha=3.0',
                     '--agent.low_alpha=3.0', '--agent.discount=0.995', '--preset=cpu', '--seed=0',
                     '--save_dir=out', '--run_group=table1_cpu', f'--run_name={c.run_name}', '--progress=False']
    paper = cells.enumerate_cells('t', VARIANTS[:1], TASKS[:1], [0], 'paper')[0].cmd
    assert '--eval_episodes=50' in paper and '--preset=cpu' not in paper
    with pytest.raises(ValueError, match='same run directory'):
        cells.enumerate_cells('t', VARIANTS[:1] * 2, TASKS, [0], 'cpu')
    with pytest.raises(ValueError, match='no "__"'):
        cells.parse_cell('a__b --agent=agents/hiql.py')
    with pytest.raises(ValueError, match='SCALE must be one of'):
        cells.enumerate_cells('t', VARIANTS, TASKS, [0], 'gpu')


def test_task_overrides_and_names():
    assert cells.task_overrides('gcbc', 'humanoidmaze-giant-navigate-v0') == []
    assert cells.task_overrides('gciql', 'pointmaze-medium-navigate-v0') == ['--agent.alpha=0.003']
    assert cells.task_overrides('hiql', 'humanoidmaze-medium-navigate-v0') == [
        '--agent.high_alpha=3.0', '--agent.low_alpha=3.0', '--agent.discount=0.995', '--agent.subgoal_steps=100']
    cmd = cells.build_command('py', cells.parse_cell('v --agent=agents/qrl.py --agent.alpha=1'),
                              'antmaze-giant-navigate-v0', 0, 'cpu', 'exp', 'g', 'r', [])
    assert [a for a in cmd if a.startswith('--agent.')] == ['--agent.alpha=1', '--agent.discount=0.995']
    # a flag of the extra arguments wins over the scale's
    cmd = cells.build_command('py', VARIANTS[0], TASKS[0], 0, 'paper', 'exp', 'g', 'r', ['--eval_episodes=5'])
    assert '--eval_episodes=50' not in cmd and cmd[-1] == '--eval_episodes=5'
    assert cells.parse_task('antmaze-large-navigate-v0') == ('ant', 'large', 'navigate', 'antmaze-large-v0')
    assert cells.fill('{env}/{body}/{maze}/{noisy}', 'pointmaze-teleport-navigate-v0') == (
        'pointmaze-teleport-v0/point/teleport/pointmaze-teleport-navigate_noise30-v0')
    with pytest.raises(ValueError, match='unknown placeholder'):
        cells.fill('{seed}', TASKS[0])
    with pytest.raises(ValueError, match='is not <body>maze'):
        cells.parse_task('cube-single-play-v0')
    known = r"\(known: \['ant', 'humanoid', 'point'\]\)"
    with pytest.raises(ValueError, match=r"no D_low noise level for body 'cube' " + known):
        cells.noisy_dataset('cubemaze-single-play-v0')
    from envs.env_utils import SUBOPTIMAL_NOISE, dataset_name_for, suboptimal_dataset_name
    for task in ('pointmaze-teleport-navigate-v0', 'antmaze-giant-navigate-v0', 'humanoidmaze-large-navigate-v0'):
        body, _, _, env = cells.parse_task(task)
        # the data layer's name rule and noise table, not a copy of them
        assert cells.noisy_dataset(task) == suboptimal_dataset_name(task)
        assert cells.noisy_dataset(task) == dataset_name_for(env, 'navigate', SUBOPTIMAL_NOISE[f'{body}maze'])
    assert cells.noisy_dataset('pointmaze-medium-navigate-v0') == 'pointmaze-medium-navigate_noise30-v0'
    assert cells.noisy_dataset('humanoidmaze-large-navigate-v0') == 'humanoidmaze-large-navigate_noise2-v0'
    assert cells.normalize_task('antmaze-large') == 'antmaze-large-navigate-v0'
    assert cells.normalize_task('antmaze-large-stitch-v0') == 'antmaze-large-stitch-v0'


# --- scripts/hyperparameters.sh against the sweep's table -------------------------------------------------
def _values(flags):
    """[(key, value)] of ``--agent.KEY=VALUE`` flags in order, values as numbers (10.0 and 10 agree)."""
    return [(a.split('=', 1)[0], float(a.split('=', 1)[1])) for a in flags if a.startswith('--agent.')]


def script_cells(text):
    """{(task, agent): the flags of its ``run`` line} of scripts/hyperparameters.sh, read as text."""
    out = {}
    for line in text.splitlines():
        if not line.startswith('run --'):
            continue
        args = shlex.split(line)[1:]
        task = next(a.split('=', 1)[1] for a in args if a.startswith('--env_name='))
        key = (task, cells.agent_of(args))
        assert key not in out, f'{key} twice in scripts/hyperparameters.sh'
        out[key] = args
    return out


def test_hyperparameters_sh_is_the_override_table():
    """Every per-task flag of scripts/hyperparameters.sh is tools.cells's override, in the same order, and
    every other flag is the agent file or (DreamHIQL only) the noisy dataset of the same maze."""
    with open(HYPERPARAMETERS_SH) as f:
        found = script_cells(f.read())
    assert len(found) == 8 * 7
    for (task, agent), args in found.items():
        assert args[0] == f'--env_name={task}' and args[1] == f'--agent=agents/{agent}.py', args
        assert _values(args) == _values(cells.task_overrides(agent, task)), (task, agent)
        rest = [a for a in args[2:] if not a.startswith('--agent.')]
        expected = [f'--suboptimal_dataset_name={cells.noisy_dataset(task)}'] if agent == 'dream_hiql' else []
        assert rest == expected, (task, agent)


@pytest.mark.e2e
def test_hyperparameters_sh_runs_the_commands_of_table1_sweep(tmp_path, monkeypatch):
    """At the paper scale, scripts/hyperparameters.sh and scripts/sweeps/table1.sh run the same cells
    with the same flags (flag values compared as numbers), apart from where the sweep files the run."""
    for name in SWEEP_ENV:
        monkeypatch.delenv(name, raising=False)
    env = dict(os.environ, DRY_RUN='1', SEEDS='0', SCALE='paper', SAVE_DIR=str(tmp_path), PYTHON=sys.executable)
    theirs = subprocess.run(['bash', HYPERPARAMETERS_SH], env=env, capture_output=True, text=True, check=True,
                            timeout=60).stdout
    ours = subprocess.run(['bash', os.path.join(REPO, 'scripts', 'sweeps', 'table1.sh')], env=env,
                          capture_output=True, text=True, check=True, timeout=60).stdout
    identity = re.compile(r'^--(save_dir|run_group|run_name|progress)=')

    def by_cell(out):
        table = {}
        for line in out.splitlines():
            if line.startswith('#'):
                continue
            assert shlex.split(line)[1] == 'main.py'
            args = [a for a in shlex.split(line)[2:] if not identity.match(a)]  # without PYTHON main.py
            task = next(a.split('=', 1)[1] for a in args if a.startswith('--env_name='))
            numbers = dict(_values(args))
            others = sorted(a for a in args if not a.startswith('--agent.'))
            table[(task, cells.agent_of(args))] = (numbers, others)
        return table

    script, sweep = by_cell(theirs), by_cell(ours)
    assert set(script) == set(sweep) and len(script) == 8 * 7
    for key in script:
        assert script[key] == sweep[key], key
    assert all('--eval_episodes=50' in others and '--seed=0' in others for _, others in script.values())
    assert cells.SCALE_ARGS['paper'] == ['--eval_episodes=50']
