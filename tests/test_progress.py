"""tools.progress on hand-made run directories: steps, speed, evaluations still due and time left."""

import csv
import json
import os

import pytest

from tools import progress


def write_run(root, name, train_steps, eval_interval, train_rows, eval_rows):
    """flags.json, train.csv (step, updates/s) and eval.csv (step, success, eval time) of one run."""
    path = os.path.join(root, name)
    os.makedirs(path)
    with open(os.path.join(path, 'flags.json'), 'w') as f:
        json.dump({'flags': {'train_steps': train_steps, 'eval_interval': eval_interval}, 'agent': {}}, f)
    for file, header, rows in (('train.csv', ['step', progress.SPEED], train_rows),
                               ('eval.csv', ['step', progress.OVERALL, progress.EVAL_TIME], eval_rows)):
        with open(os.path.join(path, file), 'w', newline='') as f:
            w = csv.writer(f)
            w.writerow(header)
            w.writerows(rows)
    return path


@pytest.mark.parametrize('last_eval, train_steps, interval, due', [
    (1, 50_000, 25_000, 2),  # 25k and 50k
    (25_000, 50_000, 25_000, 1),  # 50k
    (50_000, 50_000, 25_000, 0),
    (1, 1000, 300, 4),  # 300, 600, 900 and the last step 1000
    (900, 1000, 300, 1),  # the last step
])
def test_evaluations_due(last_eval, train_steps, interval, due):
    assert progress.evaluations_due(last_eval, train_steps, interval) == due


def test_progress_of_running_and_finished(tmp_path):
    running = write_run(tmp_path, 'a__sd0', 50_000, 25_000, [(1000, 10.0), (12_000, 20.0)],
                        [(1, 0.0, 30.0)])
    finished = write_run(tmp_path, 'b__sd0', 400, 200, [(400, 50.0)], [(1, 0.0, 2.0), (200, 0.5, 2.0), (400, 0.75, 2.0)])
    now = os.path.getmtime(os.path.join(running, 'train.csv')) + 90
    p = progress.progress_of(running, now=now)
    assert (p['status'], p['step'], p['train_steps'], p['speed']) == ('unfinished', 12_000, 50_000, 20.0)
    # 38k updates at 20 upd/s, then two evaluations of 30 s each.
    assert p['left_s'] == pytest.approx(38_000 / 20 + 2 * 30)
    assert p['idle_s'] == pytest.approx(90, abs=1)
    q = progress.progress_of(finished)
    assert (q['status'], q['success'], q['success_step'], q['left_s']) == ('finished', 0.75, 400, 0.0)

    lines = progress.report([running, finished], now=now)
    assert lines[0].startswith('a__sd0  unfinished  12000/50000  0.0% @ 1  20.0 upd/s  left 32m')
    assert lines[1].startswith('b__sd0  finished  400/400  75.0% @ 400')
    assert lines[-1] == '# 2 runs: 1 finished, 1 unfinished; time left in all 32m'
    assert len(progress.report([running, finished], active_only=True)) == 2  # one run and the summary


def test_run_without_logs_has_unknown_time_left(tmp_path):
    path = os.path.join(tmp_path, 'c__sd0')
    os.makedirs(path)
    with open(os.path.join(path, 'flags.json'), 'w') as f:
        json.dump({'flags': {'train_steps': 100, 'eval_interval': 50}}, f)
    p = progress.progress_of(path)
    assert (p['status'], p['step'], p['left_s']) == ('missing', 0, None)
    assert progress.report([path])[-1].endswith('time left in all 0s (+1 runs with no speed logged yet)')


def test_cli_errors_on_a_missing_folder(tmp_path, capsys):
    with pytest.raises(SystemExit) as e:
        progress.main([str(tmp_path / 'nope')])
    assert 'is not a directory' in str(e.value)


def test_format_duration():
    assert [progress.format_duration(s) for s in (None, 40, 720, 3900)] == ['?', '40s', '12m', '1h05m']
