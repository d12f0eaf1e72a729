"""tools.rebuild: results/cpu rebuilt from its committed run logs prints every number it printed before the
results layer became data (tests/numbers_before.json), and the committed files are what the code writes now."""

import json
import os

import pytest

from tools import number_check as numbers, rebuild
from tools.runs import REPO_ROOT


@pytest.fixture(scope='module')
def rebuilt(tmp_path_factory):
    out = tmp_path_factory.mktemp('cpu')
    rebuild.rebuild(str(out), rebuild.os.path.join(rebuild.SOURCE, "runs"))
    return out


def test_every_number_of_the_old_tables_is_printed_again(rebuilt):
    with open(os.path.join(REPO_ROOT, 'tests', 'numbers_before.json')) as f:
        before = [tuple(r) for r in json.load(f)['rows']]
    assert len(before) > 800
    assert numbers.missing(before, numbers.rows(str(rebuilt))) == []


def test_the_numbers_check_catches_a_changed_number(rebuilt):
    """One digit of one cell changed, one row dropped: each is named."""
    rows = numbers.rows(str(rebuilt))
    name, key, values = next(r for r in rows if r[0] == 'table3.md' and r[2])
    changed = [(name, key, [values[0] + '1'] + values[1:])]
    assert numbers.missing(changed, rows) == [(name, key, values[0] + '1')]
    assert numbers.missing(rows, [r for r in rows if r[1] != key]) != []


def test_the_committed_files_are_the_rebuild(rebuilt):
    """results/cpu holds exactly what `python -m tools.rebuild` writes (Markdown and CSV byte for byte), at most
    30 entries."""
    committed = os.path.join(REPO_ROOT, 'results', 'cpu')
    written = sorted(os.listdir(rebuilt))
    assert sorted(set(os.listdir(committed)) - {'runs', 'README.md', 'provenance.md'}) == written
    assert len(os.listdir(committed)) <= 30
    for name in (n for n in written if not n.endswith('.png')):
        with open(os.path.join(rebuilt, name), 'rb') as new, open(os.path.join(committed, name), 'rb') as old:
            assert new.read() == old.read(), f'{name} differs from the committed results/cpu/{name}'
