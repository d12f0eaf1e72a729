"""tools.rebuild: the committed results/cpu files rebuilt from the committed run logs, compared byte for byte.

The fast test rebuilds the outputs that need no bootstrap (the learning curves and their PNGs, groups.csv and the
mechanism tables: every number of the loader, the grouping, the per-seed scores and the figures' drawing calls);
Table 3 with its intervals (10000 resamples per estimate, as committed) takes minutes and is in the e2e tier.
"""

import os

import pytest

from tools import rebuild

COMMITTED = os.path.join(rebuild.REPO_ROOT, rebuild.SOURCE)


def assert_same_bytes(out_dir, names):
    for name in names:
        with open(os.path.join(out_dir, name), 'rb') as new, open(os.path.join(COMMITTED, name), 'rb') as old:
            assert new.read() == old.read(), f'{name} differs from the committed {rebuild.SOURCE}/{name}'


def test_rebuild_reproduces_the_committed_curves_groups_and_mechanism_tables(tmp_path):
    rebuild.rebuild(tmp_path, only=('curves', 'mechanism'))
    written = sorted(os.listdir(tmp_path))
    assert {'curves.md', 'curves.csv', 'groups.csv', 'curves_pointmaze-large-navigate-v0_cpu.png',
            'mechanism_pointmaze-large.md', 'mechanism_antmaze-medium.md'} <= set(written)
    assert len(written) == 3 + 7 + 6  # curves.md/.csv, groups.csv, a PNG per task, a mechanism table per task
    assert_same_bytes(tmp_path, written)


@pytest.mark.e2e
def test_rebuild_reproduces_the_committed_table3(tmp_path):
    rebuild.rebuild(tmp_path, only=('table3',))
    assert sorted(os.listdir(tmp_path)) == ['groups.csv', 'table3.csv', 'table3.md', 'table3_profile.png',
                                            'table3_stats.csv']
    assert_same_bytes(tmp_path, os.listdir(tmp_path))
