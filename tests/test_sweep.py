"""tools.sweep and the sweep scripts: sharding, skipping finished cells, resuming, the worker pool, Ray."""

import csv
import json
import os
import shlex
import subprocess
import sys
import time

import pytest

from tests.test_aggregate import DREAM_CONFIG, STEPS3, make_run
from tools import cells, export_runs, sweep
from tools.runs import has_rolling_checkpoint, run_status

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
TASK = 'antmaze-teleport-navigate-v0'


# --- the sweep runner -------------------------------------------------------------------------------
SWEEP_ENV = ('SEEDS', 'TASKS', 'SCALE', 'SHARD', 'DRY_RUN', 'WORKERS', 'RAY_ADDRESS', 'SAVE_DIR', 'EXTRA_ARGS',
             'PYTHON', 'UNFINISHED', 'NOISY_DIR', 'RATIOS', 'VARIANTS', 'ACTIVE_GRACE_S')


@pytest.fixture(autouse=True)
def clean_sweep_env(monkeypatch):
    """The runner reads its defaults from the environment: start every test from none of them."""
    for name in SWEEP_ENV:
        monkeypatch.delenv(name, raising=False)


VARIANTS = [cells.parse_cell('hiql --agent=agents/hiql.py'),
            cells.parse_cell('group=table1 dream --agent=agents/dream_hiql.py --suboptimal_dataset_name={noisy}')]
TASKS = ['pointmaze-medium-navigate-v0', 'antmaze-giant-navigate-v0']


def test_shard():
    all_cells = cells.enumerate_cells('t', VARIANTS, TASKS, [0, 1, 2], 'cpu')
    parts = [sweep.shard(all_cells, i, 4) for i in range(4)]
    assert [c.index for c in parts[1]] == [1, 5, 9]
    assert sorted(c.index for p in parts for c in p) == list(range(12))
    assert sweep.parse_shard('2/5') == (2, 5)
    for bad in ('5/5', '1', 'a/b', '0/0'):
        with pytest.raises(ValueError):
            sweep.parse_shard(bad)


def write_finished(run_dir, last_step, train_steps=10, age_s=3600):
    """A run directory whose eval.csv stops at ``last_step``; its files last changed ``age_s`` seconds ago."""
    os.makedirs(run_dir, exist_ok=True)
    with open(os.path.join(run_dir, 'flags.json'), 'w') as f:
        json.dump(dict(flags=dict(train_steps=train_steps)), f)
    with open(os.path.join(run_dir, 'eval.csv'), 'w') as f:
        f.write(f'step,evaluation/overall_success\n1,0.0\n{last_step},0.5\n')
    for name in ('flags.json', 'eval.csv'):
        os.utime(os.path.join(run_dir, name), (time.time() - age_s,) * 2)


def sweep_argv(save_dir, *extra):
    return ['--experiment=t', '--cell=hiql --agent=agents/hiql.py', '--cell=gcbc --agent=agents/gcbc.py',
            '--tasks=pointmaze-medium antmaze-medium', '--seeds=0', '--scale=cpu', f'--save_dir={save_dir}',
            '--python=py', *extra]


def test_dry_run_skips_finished_and_restarts_unfinished(tmp_path):
    save = str(tmp_path / 'exp')
    write_finished(os.path.join(save, 't_cpu', 'pointmaze-medium-navigate-v0__hiql__sd0'), 10)
    write_finished(os.path.join(save, 't_cpu', 'pointmaze-medium-navigate-v0__gcbc__sd0'), 5)  # unfinished
    lines = []
    assert sweep.main(sweep_argv(save, '--dry_run'), echo=lines.append) == 0
    assert lines[0] == '# t (cpu): 4 cells, shard 0/1: 4, 1 finished (skipped), 3 to run (1 unfinished: restarted)'
    assert lines[1].startswith('# skip (finished): py main.py --env_name=pointmaze-medium-navigate-v0 '
                               '--agent=agents/hiql.py')
    assert lines[2].endswith('--run_name=pointmaze-medium-navigate-v0__gcbc__sd0 --progress=False --overwrite')
    assert '--overwrite' not in lines[3] and 'antmaze-medium-navigate-v0__hiql__sd0' in lines[3]
    assert len(lines) == 5
    # --unfinished=resume continues where main.py left its rolling checkpoint, else restarts
    lines = []
    sweep.main(sweep_argv(save, '--dry_run', '--unfinished=resume'), echo=lines.append)
    assert lines[2].endswith('--overwrite')
    checkpoint = os.path.join(save, 't_cpu', 'pointmaze-medium-navigate-v0__gcbc__sd0', 'checkpoint.msgpack')
    open(checkpoint, 'w').close()
    os.utime(checkpoint, (time.time() - 3600,) * 2)
    lines = []
    sweep.main(sweep_argv(save, '--dry_run', '--unfinished=resume'), echo=lines.append)
    assert lines[2].endswith('--progress=False --resume')
    assert lines[0].endswith('3 to run (0 unfinished: restarted, 1 resumed)')
    lines = []
    sweep.main(sweep_argv(save, '--dry_run', '--shard=1/2'), echo=lines.append)
    assert [line.split('--run_name=')[1].split()[0] for line in lines[1:]] == [
        'pointmaze-medium-navigate-v0__gcbc__sd0', 'antmaze-medium-navigate-v0__gcbc__sd0']
    assert not os.path.exists(os.path.join(save, 't_cpu', 'antmaze-medium-navigate-v0__hiql__sd0'))


def test_variants_keep_only_the_named_cells(tmp_path, monkeypatch):
    """VARIANTS picks cells by variant name (numbered and sharded after the pick); an unknown name is an error."""
    save = str(tmp_path / 'exp')
    lines = []
    assert sweep.main(sweep_argv(save, '--dry_run', '--variants=gcbc'), echo=lines.append) == 0
    assert lines[0] == '# t (cpu): 2 cells, shard 0/1: 2, 0 finished (skipped), 2 to run (0 unfinished: restarted)'
    assert [line.split('--run_name=')[1].split()[0] for line in lines[1:]] == [
        'pointmaze-medium-navigate-v0__gcbc__sd0', 'antmaze-medium-navigate-v0__gcbc__sd0']
    monkeypatch.setenv('VARIANTS', 'hiql')
    lines = []
    sweep.main(sweep_argv(save, '--dry_run', '--shard=1/2'), echo=lines.append)
    assert [line.split('--run_name=')[1].split()[0] for line in lines[1:]] == ['antmaze-medium-navigate-v0__hiql__sd0']
    with pytest.raises(SystemExit, match='VARIANTS names crl, which this sweep does not have; choose from hiql gcbc'):
        sweep.main(sweep_argv(save, '--dry_run', '--variants=hiql crl'))


def test_resume_continues_from_the_rolling_checkpoint(tmp_path):
    """--unfinished=resume continues a run that holds main.py's rolling checkpoint, and restarts one without."""
    from utils.run_dir import ROLLING_CHECKPOINT
    name = ROLLING_CHECKPOINT
    save = str(tmp_path / 'exp')
    run_dir = os.path.join(save, 't_cpu', 'pointmaze-medium-navigate-v0__hiql__sd0')
    write_finished(run_dir, 5)  # unfinished
    lines = []
    sweep.main(sweep_argv(save, '--dry_run', '--unfinished=resume', '--tasks=pointmaze-medium'), echo=lines.append)
    assert lines[1].endswith('--overwrite')  # no checkpoint yet: restarted
    open(os.path.join(run_dir, name), 'w').close()
    os.utime(os.path.join(run_dir, name), (time.time() - 3600,) * 2)
    lines = []
    sweep.main(sweep_argv(save, '--dry_run', '--unfinished=resume', '--tasks=pointmaze-medium'), echo=lines.append)
    assert lines[1].endswith('--progress=False --resume')
    assert has_rolling_checkpoint(run_dir)


def test_unfinished_but_active_run_is_left_alone(tmp_path, monkeypatch):
    save = str(tmp_path / 'exp')
    write_finished(os.path.join(save, 't_cpu', 'pointmaze-medium-navigate-v0__hiql__sd0'), 5, age_s=10)
    lines = []
    sweep.main(sweep_argv(save, '--dry_run', '--tasks=pointmaze-medium'), echo=lines.append)
    assert lines[0] == ('# t (cpu): 2 cells, shard 0/1: 2, 0 finished (skipped), 1 active elsewhere (skipped: '
                        'files changed in the last 600 s; ACTIVE_GRACE_S=0 runs them when nothing else does), '
                        '1 to run (0 unfinished: restarted)')
    assert lines[1].startswith('# skip (active: files changed in the last 600 s): ')
    lines = []
    sweep.main(sweep_argv(save, '--dry_run', '--tasks=pointmaze-medium', '--active_grace_s=0'), echo=lines.append)
    assert lines[1].endswith('--overwrite')
    # the scripts' interface: ACTIVE_GRACE_S=0 after a crash picks the run up at once
    monkeypatch.setenv('ACTIVE_GRACE_S', '0')
    lines = []
    sweep.main(sweep_argv(save, '--dry_run', '--tasks=pointmaze-medium'), echo=lines.append)
    assert lines[1].endswith('--overwrite') and 'active' not in lines[0]


def fake_finish_cmd(tmp_path):
    """A --dry_run_cmd that makes the cell's run directory look finished (flags.json + eval.csv)."""
    write_finished(str(tmp_path / 'template'), 10)
    src = shlex.quote(str(tmp_path / 'template'))
    return f'mkdir -p {{run_dir}} && cp {src}/flags.json {src}/eval.csv {{run_dir}}/ && echo ran {{run_name}}'


def test_a_cell_finished_by_another_sweep_after_planning_is_skipped_at_launch(tmp_path):
    """Two sweeps share cells: the first cell's command finishes the second cell's run (as another
    machine would), so the second cell is skipped when its turn comes instead of failing on an
    existing run directory."""
    save = str(tmp_path / 'exp')
    write_finished(str(tmp_path / 'template'), 10)
    src = shlex.quote(str(tmp_path / 'template'))
    other = shlex.quote(os.path.join(save, 't_cpu', 'pointmaze-medium-navigate-v0__gcbc__sd0'))
    cmd = (f'mkdir -p {{run_dir}} {other} && cp {src}/flags.json {src}/eval.csv {{run_dir}}/ && '
           f'cp {src}/flags.json {src}/eval.csv {other}/ && touch {{run_dir}}.ran')
    lines = []
    argv = sweep_argv(save, '--tasks=pointmaze-medium', f'--dry_run_cmd={cmd}')
    assert sweep.main(argv, echo=lines.append) == 0
    ran = sorted(f for f in os.listdir(os.path.join(save, 't_cpu')) if f.endswith('.ran'))
    assert ran == ['pointmaze-medium-navigate-v0__hiql__sd0.ran']
    assert any('skip t_cpu/pointmaze-medium-navigate-v0__gcbc__sd0' in line for line in lines), lines
    assert lines[-1] == '# 1 of 1 cells succeeded (1 more skipped at launch: finished or running elsewhere)'


def test_worker_pool_runs_cells_then_skips_them(tmp_path):
    save = str(tmp_path / 'exp')
    lines = []
    argv = sweep_argv(save, '--workers=2', f'--dry_run_cmd={fake_finish_cmd(tmp_path)}')
    assert sweep.main(argv, echo=lines.append) == 0
    assert lines[-1] == '# 4 of 4 cells succeeded'
    names = sorted(os.listdir(os.path.join(save, 't_cpu')))
    assert names == ['_logs', 'antmaze-medium-navigate-v0__gcbc__sd0', 'antmaze-medium-navigate-v0__hiql__sd0',
                     'pointmaze-medium-navigate-v0__gcbc__sd0', 'pointmaze-medium-navigate-v0__hiql__sd0']
    with open(os.path.join(save, 't_cpu', '_logs', 'antmaze-medium-navigate-v0__hiql__sd0.log')) as f:
        log = f.read()
    assert log.startswith('# commit: ') and 'ran antmaze-medium-navigate-v0__hiql__sd0' in log
    lines = []
    assert sweep.main(argv, echo=lines.append) == 0  # everything finished now: nothing runs
    assert lines == ['# t (cpu): 4 cells, shard 0/1: 4, 4 finished (skipped), 0 to run (0 unfinished: restarted)']


def test_each_cell_log_names_the_commit_at_its_own_start(tmp_path, monkeypatch):
    """A commit made while a sweep runs shows in the logs of the cells started after it."""
    commits = iter(['aaaaaaa', 'bbbbbbb-dirty'])
    monkeypatch.setattr(sweep, 'git_commit', lambda: next(commits))
    save = str(tmp_path / 'exp')
    argv = sweep_argv(save, '--workers=1', '--tasks=pointmaze-medium', f'--dry_run_cmd={fake_finish_cmd(tmp_path)}')
    assert sweep.main(argv, echo=lambda _: None) == 0
    heads = []
    for name in ('pointmaze-medium-navigate-v0__hiql__sd0', 'pointmaze-medium-navigate-v0__gcbc__sd0'):
        with open(os.path.join(save, 't_cpu', '_logs', f'{name}.log')) as f:
            heads.append(f.readline())
    assert heads == ['# commit: aaaaaaa\n', '# commit: bbbbbbb-dirty\n']


def test_failed_cell_fails_the_sweep(tmp_path):
    lines = []
    rc = sweep.main(sweep_argv(str(tmp_path), '--seeds=0', '--tasks=pointmaze-medium', '--dry_run_cmd=exit 3'),
                    echo=lines.append)
    assert rc == 1 and 'FAILED (exit 3)' in '\n'.join(lines)


@pytest.mark.parametrize('script,n_cells', [('table1.sh', 7), ('table2.sh', 21), ('table3.sh', 3), ('fig3.sh', 10),
                                          ('fig6.sh', 3), ('figs45.sh', 2), ('ablation.sh', 6)])
@pytest.mark.e2e
def test_sweep_scripts_dry_run(script, n_cells, tmp_path):
    env = dict(os.environ, DRY_RUN='1', SEEDS='0', TASKS='pointmaze-teleport', SCALE='cpu',
               SAVE_DIR=str(tmp_path), PYTHON=sys.executable)
    out = subprocess.run(['bash', os.path.join(REPO, 'scripts', 'sweeps', script)], env=env, capture_output=True,
                         text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    commands = [line for line in out.stdout.splitlines() if not line.startswith('#')]
    assert len(commands) == n_cells
    assert all(' main.py --env_name=pointmaze-teleport-navigate-v0 ' in c and '--preset=cpu' in c for c in commands)
    assert os.listdir(tmp_path) == []  # a dry run creates nothing


@pytest.mark.e2e
def test_cpu_results_pipeline_dry_run(tmp_path):
    script = os.path.join(REPO, 'scripts', 'sweeps', 'cpu_results.sh')
    env = dict(os.environ, DRY_RUN='1', SEEDS='0', TASKS='pointmaze-teleport-navigate-v0',
               FIG_TASK='pointmaze-teleport-navigate-v0', SAVE_DIR=str(tmp_path), PYTHON=sys.executable,
               STEPS='table3 table1 fig6 fig3 giant')
    out = subprocess.run(['bash', script], env=env, capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    commands = [line for line in out.stdout.splitlines() if not line.startswith(('#', '=='))]
    assert len(commands) == 3 + 7 + 3 + 10 + 1  # the four sweeps' cells for one task and one seed, giant's HIQL
    assert 'main.py --env_name=antmaze-giant-navigate-v0 --agent=agents/hiql.py' in commands[-1]
    assert '--agent.discount=0.995' in commands[-1] and '--seed=0' in commands[-1]
    assert all('--preset=cpu' in c for c in commands) and os.listdir(tmp_path) == []
    bad = subprocess.run(['bash', script], env=dict(env, STEPS='table3 tabel1'), capture_output=True, text=True)
    assert bad.returncode == 2 and 'unknown step: tabel1' in bad.stderr and bad.stdout == ''


@pytest.mark.e2e
def test_cpu_results_export_step_writes_every_table(tmp_path):
    """STEPS=export: the sweep's logs are copied to OUT/runs and every table and figure is built there."""
    from tools.frame import MECHANISM
    save, out = tmp_path / 'sweeps', tmp_path / 'out'
    columns = {c: 0.5 for c in MECHANISM}
    for seed in (0, 1):
        make_run(str(save / 'table1_cpu'), f'{TASK}__hiql__sd{seed}', seed, [0.0, 0.4, 0.5], STEPS3)
        dream = make_run(str(save / 'table1_cpu'), f'{TASK}__dream_hiql__sd{seed}', seed, [0.0, 0.5, 0.7], STEPS3,
                         agent=DREAM_CONFIG, mode='decoupled')
        write_train_csv(dream, [dict(columns, step=s) for s in (200, 400)])
    # a seed Table 1 has and Fig. 3's sweep (SEEDS=0 1) did not run: in Table 1, not in Fig. 3's default point
    late = make_run(str(save / 'table1_cpu'), f'{TASK}__dream_hiql__sd2', 2, [0.0, 0.5, 0.4], STEPS3,
                    agent=DREAM_CONFIG, mode='decoupled')
    write_train_csv(late, [dict(columns, step=s) for s in (200, 400)])
    make_run(str(save / 'table3_cpu'), f'{TASK}__hiql_merged__sd0', 0, [0.0, 0.3, 0.4], STEPS3, mode='merged')
    make_run(str(save / 'fig3_cpu'), f'{TASK}__aplus0.3__sd0', 0, [0.0, 0.2, 0.3], STEPS3,
             agent=dict(DREAM_CONFIG, a_plus=0.3), mode='decoupled')
    env = dict(os.environ, STEPS='export', TASKS=TASK, SAVE_DIR=str(save), OUT=str(out), PYTHON=sys.executable,
               SEEDS='0 1', REPS='200')  # few resamples: the tables' layout is tested here, not their intervals
    proc = subprocess.run(['bash', os.path.join(REPO, 'scripts', 'sweeps', 'cpu_results.sh')], env=env,
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    for name in ('table1.md', 'table3.md', 'figs45.md', 'figs45.png', 'curves.png', 'mechanism.md', 'runs.csv'):
        assert (out / name).exists(), name
    assert sorted(os.listdir(out / 'runs' / 'table1_cpu')) == sorted(os.listdir(save / 'table1_cpu'))
    rows = read_rows(out / 'figs45.csv')
    assert float(next(r for r in rows if r['kind'] == 'improvement_vs_size')['mean']) == pytest.approx(10.0)
    # Fig. 3 at its declared seeds 0-2: A_plus 0.3 (seed 0) and 0.5 (DreamHIQL's Table 1 runs: (70 + 70 + 40) / 3)
    cells = [(r['arm'], r['mean']) for r in read_rows(out / 'fig3.csv') if r['kind'] == 'cell' and r['mean']]
    assert cells == [('a_plus=0.3', '30'), ('a_plus=0.5', '60'), ('HIQL on D_high', '50')]
    assert {r['agent'] for r in read_rows(out / 'runs.csv')} == {'hiql', 'dream_hiql', 'hiql_merged'}


def read_rows(path):
    with open(path, newline='') as f:
        return list(csv.DictReader(line for line in f if not line.startswith('#')))


def test_ray_missing_gives_install_hint(tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, 'ray', None)  # makes `import ray` raise ImportError
    with pytest.raises(SystemExit, match='pip install ray'):
        sweep.main(sweep_argv(str(tmp_path), '--ray_address=local', '--dry_run_cmd=true'), echo=lambda _: None)


@pytest.mark.e2e
def test_ray_local_cluster_runs_two_cells(tmp_path):
    pytest.importorskip('ray', reason='ray is optional (requirements-sweeps.txt); the Ray path is not tested here')
    save = str(tmp_path / 'exp')
    lines = []
    argv = sweep_argv(save, '--tasks=pointmaze-medium', '--ray_address=local', '--ray_local_cpus=1',
                      '--dry_run_cmd=mkdir -p {run_dir} && echo {variant} > {run_dir}/marker')
    assert sweep.main(argv, echo=lines.append) == 0
    for variant in ('hiql', 'gcbc'):
        with open(os.path.join(save, 't_cpu', f'pointmaze-medium-navigate-v0__{variant}__sd0', 'marker')) as f:
            assert f.read().strip() == variant
    assert lines[-1] == '# 2 of 2 cells succeeded'


# --- tools.mechanism: DreamHIQL's logged metrics over seeds ------------------------------------------
def write_train_csv(run_dir, rows):
    os.makedirs(run_dir, exist_ok=True)
    with open(os.path.join(run_dir, 'train.csv'), 'w', newline='') as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)


@pytest.mark.e2e
def test_ablation_script_reads_the_committed_constant_and_adds_xy_on_ant_mazes(tmp_path):
    env = dict(os.environ, DRY_RUN='1', SEEDS='0', SCALE='cpu', SAVE_DIR=str(tmp_path), PYTHON=sys.executable)
    script = os.path.join(REPO, 'scripts', 'sweeps', 'ablation.sh')
    out = subprocess.run(['bash', script], env=dict(env, TASKS='pointmaze-large'), capture_output=True, text=True,
                         timeout=60)
    assert out.returncode == 0, out.stderr
    # the learned R's mean on D_high states over the committed seeds 0-2 (tools.mechanism --final=r_high)
    assert '--agent.novelty=constant --agent.novelty_constant=0.185 ' in out.stdout
    assert 'novelty_input' not in out.stdout
    ant = subprocess.run(['bash', script], env=dict(env, TASKS='antmaze-teleport', NOVELTY_CONSTANT='0.03'),
                         capture_output=True, text=True, timeout=60)
    commands = [c for c in ant.stdout.splitlines() if not c.startswith('#')]
    assert ant.returncode == 0 and len(commands) == 7 and '--agent.novelty_input=xy' in commands[-1]
    missing = subprocess.run(['bash', script], env=dict(env, TASKS='antmaze-teleport', CONSTANT_SEEDS='0 7'),
                             capture_output=True, text=True, timeout=60)
    assert missing.returncode == 2 and 'sd7/train.csv is missing' in missing.stderr and missing.stdout == ''
    assert os.listdir(tmp_path) == []
