"""scripts/device_check.sh: its smoke mode end to end (the GPU check cannot rot), and its missing-package error."""

import csv
import os
import subprocess
import sys

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SCRIPT = os.path.join(ROOT, 'scripts', 'device_check.sh')


@pytest.fixture(scope='module')
def smoke(tmp_path_factory):
    """One smoke run of the whole check (data, bench, two vmapped training runs): (process, out_dir)."""
    base = tmp_path_factory.mktemp('device_check')
    out = base / 'out'
    proc = subprocess.run(['bash', SCRIPT, '--smoke', f'--out_dir={out}', f'--work_dir={base / "work"}'],
                          cwd=ROOT, capture_output=True, text=True, timeout=1200,
                          env={**os.environ, 'PYTHON': sys.executable})
    return proc, out


def metrics(out):
    with open(out / 'device_check.csv') as f:
        return {(r['step'], r['metric']): r['value'] for r in csv.DictReader(f)}


def test_smoke_passes_and_reports_every_step(smoke):
    proc, out = smoke
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    report = (out / 'device_check.md').read_text()
    for heading in ('## 1. Data', '## 2. Benchmark (tiny scale', '## 3. Training: hiql, 2 vmapped seeds',
                    '## 3. Training: dream_hiql, 2 vmapped seeds', 'all steps passed'):
        assert heading in report, heading
    # sections in step order, whatever order the steps ended in
    assert report.index('## 1. Data') < report.index('## 2. Benchmark') < report.index('## 3. Training: hiql')
    assert 'main.py --env_name=pointmaze-medium-navigate-v0 --agent=agents/dream_hiql.py' in report
    assert (out / 'logs' / 'bench.csv').exists() and (out / 'logs' / 'train_dream_hiql.log').exists()


def test_smoke_measures_positive_rates_and_valid_success(smoke):
    proc, out = smoke
    assert proc.returncode == 0
    m = metrics(out)
    assert m[('device', 'platform')] == 'cpu'
    for agent in ('hiql', 'dream_hiql'):
        for key in ('host_updates_per_s', 'fused_updates_per_s', 'vmap2_seed_updates_per_s', 'fused_gflops'):
            assert float(m[('bench', f'{agent}/{key}')]) > 0, (agent, key)
        assert 0 < float(m[('bench', f'{agent}/fused_share_of_matmul')]) < 10
        assert float(m[(f'train_{agent}', 'steady_updates_per_s')]) > 0
        assert float(m[(f'train_{agent}', 'train_time_s')]) > 0
        assert 0 <= float(m[(f'train_{agent}', 'final_success_mean')]) <= 100
    # one run directory per vmapped seed, each trained to the end
    for seed in (0, 1):
        rows = list(csv.DictReader(open(out.parent / 'work' / 'runs' / 'device_check' / f'dream_hiql_sd{seed:03d}'
                                        / 'train.csv')))
        assert int(rows[-1]['step']) == 40


def test_missing_packages_without_wheels_is_one_line(tmp_path):
    """An interpreter that lacks the packages, and no wheels to install: exit 2 with one line naming the fix."""
    bare = tmp_path / 'bare'
    subprocess.run([sys.executable, '-m', 'venv', '--without-pip', str(bare)], check=True)
    proc = subprocess.run(['bash', SCRIPT, '--smoke'], cwd=ROOT, capture_output=True, text=True, timeout=120,
                          env={**os.environ, 'PYTHON': str(bare / 'bin' / 'python'),
                               'WHEEL_DIR': str(tmp_path / 'no_wheels')})
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith('error:') and 'device_wheels.sh' in lines[0], proc.stderr
