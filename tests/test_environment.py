"""utils.environment: each start of a run appends one entry to environment.json."""

import json
import os

from utils import environment


def entry(step, tag):
    return dict(start_step=step, tag=tag)


def test_each_start_appends_and_a_restart_replaces_what_came_after_it(tmp_path):
    run_dir = str(tmp_path)
    assert environment.read(run_dir) == []
    environment.record(run_dir, entry(0, 'first'))
    environment.record(run_dir, entry(3000, 'resume'))
    assert [e['tag'] for e in environment.read(run_dir)] == ['first', 'resume']
    # Killed again before its next checkpoint: the second resume from 3000 replaces the first one.
    environment.record(run_dir, entry(3000, 'resume again'))
    assert [e['tag'] for e in environment.read(run_dir)] == ['first', 'resume again']
    environment.record(run_dir, entry(0, 'overwrite'))  # --overwrite starts from step 0: nothing kept
    assert [e['tag'] for e in environment.read(run_dir)] == ['overwrite']
    assert not [n for n in os.listdir(run_dir) if n != environment.FILE]  # atomic write: no temp file left


def test_describe_names_this_process_software_and_hardware(tmp_path):
    import jax
    e = environment.describe(7)
    assert e['start_step'] == 7 and e['packages']['jax'] == jax.__version__
    assert e['backend'] == jax.default_backend() and e['device_count'] == len(jax.devices())
    assert e['cpu'] and e['python'].count('.') == 2
    environment.record(str(tmp_path), e)
    assert json.load(open(tmp_path / environment.FILE)) == [json.loads(json.dumps(e))]


def test_checkout_commit_outside_git_is_unknown(tmp_path, monkeypatch):
    from utils import environment
    assert environment.checkout_commit() != 'unknown'  # this checkout
    monkeypatch.setattr(environment, 'REPO_ROOT', str(tmp_path))
    assert environment.checkout_commit() == 'unknown' and environment.checkout_commit(mark_dirty=True) == 'unknown'
