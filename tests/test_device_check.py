"""scripts/device_check.sh: its smoke mode end to end (the GPU check cannot rot), and its missing-package error."""

import csv
import importlib.metadata
import math
import os
import re
import subprocess
import sys

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SCRIPT = os.path.join(ROOT, 'scripts', 'device_check.sh')
pytestmark = pytest.mark.e2e  # the GPU check's smoke run and a fresh venv: subprocesses throughout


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


def read_rows(path):
    with open(path, newline='') as f:
        return list(csv.DictReader(f))


def number(m, step, name):
    value = float(m[(step, name)])
    assert math.isfinite(value), (step, name, value)
    return value


def test_smoke_bench_metrics_are_the_bench_csvs(smoke):
    """Every bench figure in the report is the bench's own CSV row (copied, or a ratio of its cells), and the
    rates are steps over seconds that fit inside the benchmark's own wall time."""
    proc, out = smoke
    assert proc.returncode == 0
    m = metrics(out)
    assert m[('device', 'platform')] == 'cpu' and m[('device', 'kind')] == 'cpu'
    assert m[('device', 'jax')] == importlib.metadata.version('jax')
    bench = {r['agent']: r for r in read_rows(out / 'logs' / 'bench.csv')}
    assert sorted(bench) == ['dream_hiql', 'hiql']
    peak = float(bench['hiql']['matmul_gflops'])
    assert number(m, 'bench', 'matmul_gflops') == peak and 0 < peak
    timed = 0.0  # seconds the bench's timed loops took, from its rates: steps / rate
    for agent, r in bench.items():
        assert (r['scale'], r['steps'], r['num_seeds'], float(r['matmul_gflops'])) == ('tiny', '20', '2', peak)
        host, fused, vmap, gflops = (float(r[k]) for k in ('host', 'fused', 'vmap', 'gflops'))
        assert min(host, fused, vmap, gflops) > 0
        expected = dict(host_updates_per_s=host, fused_updates_per_s=fused, vmap2_seed_updates_per_s=vmap,
                        fused_over_host=fused / host, vmap2_over_2_sequential=vmap / fused, fused_gflops=gflops,
                        fused_share_of_matmul=gflops / peak, hours_per_1M_updates_fused=1e6 / fused / 3600)
        for key, value in expected.items():
            assert number(m, 'bench', f'{agent}/{key}') == pytest.approx(value, rel=1e-12), (agent, key)
        # bench.py: 20 host updates, 20 fused updates, 2 seeds x max(2, 20 // 4) vmapped updates
        timed += 20 / host + 20 / fused + 2 * 5 / vmap
    report = (out / 'device_check.md').read_text()
    bench_seconds = float(re.search(r'## 2\. Benchmark \(tiny scale, (\d+) s with compilation\)', report).group(1))
    assert timed < bench_seconds + 1  # the timed loops are part of the benchmark's wall time


def test_smoke_training_metrics_are_what_the_runs_recorded(smoke):
    """The training figures are the runs' own train.csv and eval.csv: the steady rate is the last log
    interval's 8 updates over that interval's seconds (the step in time/train_time), success is the final
    evaluation's (5 episodes of one task: a multiple of 20 % per seed), and the parts fit in the run's wall time."""
    proc, out = smoke
    assert proc.returncode == 0
    m = metrics(out)
    report = (out / 'device_check.md').read_text()
    total = number(m, 'total', 'wall_s')
    walls = 0.0
    for agent in ('hiql', 'dream_hiql'):
        run_dirs = [out.parent / 'work' / 'runs' / 'device_check' / f'{agent}_sd{seed:03d}' for seed in (0, 1)]
        train = [read_rows(d / 'train.csv') for d in run_dirs]
        evals = [read_rows(d / 'eval.csv') for d in run_dirs]
        for t, e in zip(train, evals):  # 40 updates, logged every 8; evaluated after updates 1 and 40
            assert [r['step'] for r in t] == ['8', '16', '24', '32', '40'] and [r['step'] for r in e] == ['1', '40']
            # the seeds train in one vmapped program: one clock
            assert [r['time/train_time'] for r in t] == [r['time/train_time'] for r in train[0]]
        key = f'train_{agent}'
        rate, train_time = number(m, key, 'steady_updates_per_s'), number(m, key, 'train_time_s')
        assert rate == float(train[0][-1]['time/updates_per_sec'])
        assert train_time == float(train[0][-1]['time/train_time'])
        last_interval = train_time - float(train[0][-2]['time/train_time'])
        assert rate == pytest.approx(8 / last_interval, rel=1e-6)
        assert number(m, key, 'steady_seed_updates_per_s') == pytest.approx(2 * rate, rel=1e-12)
        eval_time = number(m, key, 'eval_time_s')
        assert eval_time == pytest.approx(sum(float(r['time/eval_time']) for e in evals for r in e), rel=1e-12)
        final = [100 * float(e[-1]['evaluation/overall_success']) for e in evals]
        assert all(0 <= x <= 100 and x / 20 == pytest.approx(round(x / 20), abs=1e-9) for x in final), final
        mean = number(m, key, 'final_success_mean')
        assert mean == pytest.approx(sum(final) / 2, abs=1e-9)
        assert f"success at step 40 per seed (%): {', '.join(f'{x:.1f}' for x in final)}; mean {mean:.1f}" in report
        wall = number(m, key, 'wall_s')
        assert train_time + eval_time < wall  # updates and evaluations run inside the main.py process
        walls += wall
    assert walls < total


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
