"""scripts/print_success.py, the quickstart's report: per-seed scores of the committed runs, what they show,
and the committed CPU-preset row it prints beside them."""

import os
import sys

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.join(ROOT, 'scripts'))
import print_success  # noqa: E402


def write_run(root, name, success):
    d = root / name
    d.mkdir(parents=True)
    (d / 'eval.csv').write_text(f'step,evaluation/overall_success\n1,0.0\n30000,{success}\n')


@pytest.mark.parametrize('dream,separated', [((0.7, 0.65), True), ((0.7, 0.6), False)])
def test_seed_lines_count_each_seed_and_say_whether_the_arms_separate(tmp_path, dream, separated):
    for seed, (high, merged, dh) in enumerate([(0.69, 0.6, dream[0]), (0.66, 0.6, dream[1])]):
        write_run(tmp_path, f'hiql_dhigh_sd{seed}', high)
        write_run(tmp_path, f'hiql_merged_sd{seed}', merged)
        write_run(tmp_path, f'dreamhiql_sd{seed}', dh)
    write_run(tmp_path, 'hiql_dhigh_sd7', 0.9)  # a seed without its other two arms is left out
    scores = print_success.seed_scores(str(tmp_path))
    assert list(scores) == [0, 1] and scores[1] == pytest.approx(
        {'HIQL(D_high)': 66.0, 'HIQL(merged)': 60.0, 'DreamHIQL': 100 * dream[1]})
    lines = print_success.seed_lines(str(tmp_path))
    assert 'HIQL(merged) below HIQL(D_high) in 2 of 2 seeds.' in lines
    assert f'HIQL(merged) below DreamHIQL in {2 if separated else 1} of 2 seeds.' in lines
    assert ('every seed shows the separation' in lines[-1]) == separated
    assert ('not a ranking' in lines[-1]) == (not separated)


def test_no_committed_seeds_is_said_not_raised(tmp_path):
    assert 'holds no complete seed' in print_success.seed_lines(str(tmp_path / 'missing'))[0]


def test_committed_lines_are_table3s_row(tmp_path):
    table = tmp_path / 'table3.csv'
    table.write_text('# command: x\nkind,task,preset,arm,versus,n,mean,lo,hi,point\n'
                     'cell,m-navigate-v0,cpu,HIQL merged,,3,60,60,60,\ncell,m-navigate-v0,cpu,HIQL on D_high,,3,75.6,72.8,80,\n'
                     'cell,m-navigate-v0,cpu,DreamHIQL,,3,77.6,75.2,79.2,\n'
                     'improvement,m-navigate-v0,cpu,DreamHIQL,HIQL merged,3,,1,1,1\n'
                     'improvement,other-v0,cpu,DreamHIQL,HIQL merged,3,,0,0,0\n')
    lines = print_success.committed_lines('m-navigate-v0', str(table))
    assert lines[0].endswith('HIQL(D_high) 75.6 [72.8, 80.0] (n=3), HIQL(merged) 60.0 [60.0, 60.0] (n=3), '
                             'DreamHIQL 77.6 [75.2, 79.2] (n=3).')
    assert lines[1:] == ['  P(DreamHIQL > HIQL merged) = 1.00 [1.00, 1.00]']
    assert print_success.committed_lines('absent-v0', str(table)) == []
