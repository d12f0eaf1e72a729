"""The mutation survey's tally and its survivors, each as the line it changed (docs/mutation.md).

    python scripts/mutation_survivors.py [--all]      # after `mutmut run` (scripts/mutation_survey.sh)
    python scripts/mutation_survivors.py --recheck tests/test_x.py ...   # run these tests on each survivor

Reads mutmut's results beside the mutated copy of the tree (``mutants/<file>.meta``, exit code per mutant) and
the mutated sources (``mutants/<file>``: every mutant is a copy of its function, ``<name>__mutmut_<n>``
beside ``<name>__mutmut_orig``). Prints, per file, the count of each verdict, then each survivor (``--all``:
also the mutants no selected test reaches) as ``function #n: original line -> mutated line``.

``--recheck`` runs the given test files against each survivor, the way mutmut runs a mutant (in the mutated
tree, ``MUTANT_UNDER_TEST`` naming it), and says which the files now kill. A test file added to setup.cfg's
selection makes mutmut reset every verdict and run the whole survey again; this checks new tests against the
survivors alone (a test added can kill a mutant, never revive one).
"""

import ast
import collections
import difflib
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
    removed = [line.strip() for line in difflib.ndiff(original, mutated) if line.startswith('- ')]
    added = [line.strip() for line in difflib.ndiff(original, mutated) if line.startswith('+ ')]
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


def main(show_uncovered=False, recheck_files=()):
    mutants_dir = os.path.join(ROOT, 'mutants')
    metas = sorted(glob.glob(os.path.join(mutants_dir, '**', '*.py.meta'), recursive=True))
    if not metas:
        sys.exit('error: no mutants/ results here; run bash scripts/mutation_survey.sh first.')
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
            if verdict != 'survived' and not (show_uncovered and verdict == 'no tests'):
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


if __name__ == '__main__':
    args = sys.argv[1:]
    main('--all' in args, [a for a in args[args.index('--recheck') + 1:] if a != '--all'] if '--recheck' in args
         else ())
