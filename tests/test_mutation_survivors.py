"""scripts/mutation_survivors.py reads mutmut's results: the unscored names a stopped survey still owes, and the
line each survivor changed (docs/mutation.md)."""

import json
import os

from scripts import mutation_survivors as survivors

MUTATED = '''\
def xǁAǁf__mutmut_orig(self, x):
    y = x + 1
    return y


def xǁAǁf__mutmut_1(self, x):
    y = x - 1
    return y


def xǁAǁf__mutmut_2(self, x):
    y = x + 2
    return y
'''


def write_results(mutants_dir, codes):
    os.makedirs(os.path.join(mutants_dir, 'agents'))
    path = os.path.join(mutants_dir, 'agents', 'a.py')
    with open(path, 'w', encoding='utf-8') as f:
        f.write(MUTATED)
    with open(path + '.meta', 'w') as f:
        json.dump({'exit_code_by_key': codes}, f)


def test_unscored_lists_only_matching_mutants_without_a_verdict(tmp_path):
    write_results(str(tmp_path), {'agents.a.xǁAǁf__mutmut_1': 1, 'agents.a.xǁAǁf__mutmut_2': None,
                                  'agents.a.xǁAǁg__mutmut_1': None})
    assert survivors.unscored(str(tmp_path), 'agents.a.*') == ['agents.a.xǁAǁf__mutmut_2',
                                                               'agents.a.xǁAǁg__mutmut_1']
    assert survivors.unscored(str(tmp_path), 'agents.a.xǁAǁf*') == ['agents.a.xǁAǁf__mutmut_2']
    assert survivors.unscored(str(tmp_path), 'agents.b.*') == []


def test_each_survivor_is_shown_as_the_line_it_changed(tmp_path):
    write_results(str(tmp_path), {})
    sources = survivors.mutant_sources(os.path.join(str(tmp_path), 'agents', 'a.py'))
    assert set(sources) == {('xǁAǁf', 'orig'), ('xǁAǁf', '1'), ('xǁAǁf', '2')}
    assert survivors.changed_line(sources[('xǁAǁf', 'orig')], sources[('xǁAǁf', '1')]) == 'y = x + 1  ->  y = x - 1'


def test_flags_parse_as_documented():
    assert survivors.parse_args(['--recheck', 'tests/a.py', 'tests/b.py']).recheck == ['tests/a.py', 'tests/b.py']
    assert survivors.parse_args(['--all']).all and survivors.parse_args([]).recheck == ()
    assert survivors.parse_args(['--unscored', 'agents.*']).unscored == 'agents.*'
    assert survivors.parse_args(['--match', 'a.*', 'b.*']).match == ['a.*', 'b.*']
    assert survivors.parse_args([]).match == ('*',)
