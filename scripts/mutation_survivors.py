"""The mutation survey's tally and its survivors, each as the line it changed (docs/mutation.md).

    python scripts/mutation_survivors.py [--all]      # after `mutmut run` (scripts/mutation_survey.sh)
    python scripts/mutation_survivors.py --recheck tests/test_x.py ...   # run these tests on each survivor
    python scripts/mutation_survivors.py --recheck tests/test_x.py --match 'agents.hiql.*'   # on some survivors
    python scripts/mutation_survivors.py --unscored 'agents.*'           # the names no verdict is recorded for

Reads mutmut's results beside the mutated copy of the tree (``mutants/<file>.meta``, exit code per mutant) and
the mutated sources (``mutants/<file>``: every mutant is a copy of its function, ``<name>__mutmut_<n>``
beside ``<name>__mutmut_orig``). Prints, per file, the count of each verdict, then each survivor (``--all``:
also the mutants no selected test reaches) as ``function #n: original line -> mutated line``.

``--recheck`` runs the given test files against each survivor, the way mutmut runs a mutant (in the mutated
tree, ``MUTANT_UNDER_TEST`` naming it), and says which the files now kill. A test file added to setup.cfg's
selection makes mutmut reset every verdict and run the whole survey again; this checks new tests against the
survivors alone (a test added can kill a mutant, never revive one).

``--unscored PATTERN`` prints the mutants matching the pattern (mutmut's names, shell-style) that have no
verdict yet. ``mutmut run NAME...`` reruns every mutant it is given, scored or not, slowest-estimated last,
so a stopped survey given a pattern spends its first hours on mutants it has already scored; given these
names it runs only what is left.
"""

import argparse
import ast
import collections
import difflib
import fnmatch
import glob
import json
import os
import re
import subprocess
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
VERDICTS = {0: 'survived', 1: 'killed', 3: 'killed', 33: 'no tests', 34: 'skipped', 35: 'suspicious',
            36: 'timeout', -24: 'timeout', 24: 'timeout', None: 'not checked'}
MUTANT = re.compile(r'^(?P<function>.+)__mutmut_(?P<n>\d+|orig)$')


def mutant_sources(path):
    """{(function, n or 'orig'): source} of every mutant copy in a mutated file."""
    text = open(path, encoding='utf-8').read()
    lines, sources = text.splitlines(), {}
    for node in ast.walk(ast.parse(text)):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)) and (m := MUTANT.match(node.name)):
            body = lines[node.lineno - 1:node.end_lineno]
            sources[(m['function'], m['n'])] = [body[0].replace(node.name, m['function'])] + body[1:]
    return sources


def changed_line(original, mutated):
    """``old -> new`` for the one line a mutant changed (the first, if several)."""
    removed = [line[2:].strip() for line in difflib.ndiff(original, mutated) if line.startswith('- ')]
    added = [line[2:].strip() for line in difflib.ndiff(original, mutated) if line.startswith('+ ')]
    return f"{removed[0] if removed else '(nothing)'}  ->  {added[0] if added else '(removed)'}"


def copy_into_mutated_tree(mutants_dir, test_files):
    """The test files as they are now, into the mutated tree (mutmut copied the tests when it made it)."""
    sys.path.insert(0, ROOT)
    from utils.files import copy_file
    for path in test_files:
        copy_file(os.path.join(ROOT, path), os.path.join(mutants_dir, path))


def recheck(mutants_dir, key, test_files):
    """True when ``test_files`` fail (kill the mutant ``key``) in the mutated tree."""
    env = dict(os.environ, MUTANT_UNDER_TEST=key)
    result = subprocess.run([sys.executable, '-m', 'pytest', '-x', '-q', '-p', 'no:cacheprovider', *test_files],
                            cwd=mutants_dir, env=env, capture_output=True, text=True)
    return result.returncode != 0


def result_files(mutants_dir):
    """mutmut's per-file results (``mutants/<file>.meta``), or a one-line exit when there are none."""
    metas = sorted(glob.glob(os.path.join(mutants_dir, '**', '*.py.meta'), recursive=True))
    if not metas:
        sys.exit('error: no mutants/ results here; run bash scripts/mutation_survey.sh first.')
    return metas


def unscored(mutants_dir, pattern):
    """Names of the mutants matching ``pattern`` that mutmut has no verdict for."""
    return [key for meta in result_files(mutants_dir)
            for key, code in json.load(open(meta))['exit_code_by_key'].items()
            if code is None and fnmatch.fnmatchcase(key, pattern)]


def main(show_uncovered=False, recheck_files=(), match=('*',)):
    mutants_dir = os.path.join(ROOT, 'mutants')
    metas = result_files(mutants_dir)
    if recheck_files:
        copy_into_mutated_tree(mutants_dir, recheck_files)
    totals = collections.Counter()
    for meta in metas:
        source_file = os.path.relpath(meta[:-len('.meta')], mutants_dir)
        codes = json.load(open(meta))['exit_code_by_key']
        counts = collections.Counter(VERDICTS.get(code, f'exit {code}') for code in codes.values())
        totals.update(counts)
        print(f"\n## {source_file}: {len(codes)} mutants, " + ', '.join(f'{v} {k}' for k, v in sorted(counts.items())))
        sources = mutant_sources(meta[:-len('.meta')])
        for key, code in sorted(codes.items(), key=lambda kv: (kv[0].rsplit('__mutmut_', 1)[0],
                                                              int(kv[0].rsplit('_', 1)[1]))):
            verdict = VERDICTS.get(code, f'exit {code}')
            listed = verdict == 'survived' or (show_uncovered and verdict == 'no tests')
            if not (listed and any(fnmatch.fnmatchcase(key, pattern) for pattern in match)):
                continue
            function, n = key.rsplit('.', 1)[1].rsplit('__mutmut_', 1)
            original, mutated = sources.get((function, 'orig')), sources.get((function, n))
            where = function.replace('ǁ', '.').lstrip('x').lstrip('_').lstrip('.')
            line = changed_line(original, mutated) if original and mutated else '(source not found)'
            if recheck_files and verdict == 'survived':
                verdict = 'killed by ' + ', '.join(recheck_files) if recheck(mutants_dir, key, recheck_files) \
                    else 'survived'
            print(f'- {verdict}: {where} #{n}: {line}')
    print('\nAll files: ' + ', '.join(f'{v} {k}' for k, v in sorted(totals.items())))


def parse_args(argv):
    parser = argparse.ArgumentParser(description='The mutation survey\'s tally and its survivors.')
    parser.add_argument('--all', action='store_true', help='also list the mutants no selected test reaches')
    parser.add_argument('--recheck', nargs='+', default=(), metavar='TEST_FILE',
                        help='run these test files on each survivor and say which they kill')
    parser.add_argument('--match', nargs='+', default=('*',), metavar='PATTERN',
                        help="list (and recheck) only the survivors whose mutmut name matches, e.g. 'agents.hiql.*'")
    parser.add_argument('--unscored', metavar='PATTERN',
                        help="print the names of the mutants matching PATTERN with no verdict yet, e.g. 'agents.*'")
    return parser.parse_args(argv)


if __name__ == '__main__':
    args = parse_args(sys.argv[1:])
    if args.unscored:
        print('\n'.join(unscored(os.path.join(ROOT, 'mutants'), args.unscored)))
    else:
        main(args.all, tuple(args.recheck), tuple(args.match))
