"""The mutation survey's tally and its survivors, each as the line it changed (docs/mutation.md).

    python scripts/mutation_survivors.py [--all]      # after `mutmut run` (scripts/mutation_survey.sh)

Reads mutmut's results beside the mutated copy of the tree (``mutants/<file>.meta``, exit code per mutant) and
the mutated sources (``mutants/<file>``: every mutant is a copy of its function, ``<name>__mutmut_<n>``
beside ``<name>__mutmut_orig``). Prints, per file, the count of each verdict, then each survivor (``--all``:
also the mutants no selected test reaches) as ``function #n: original line -> mutated line``.
"""

import ast
import collections
import difflib
import glob
import json
import os
import re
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


def main(show_uncovered=False):
    mutants_dir = os.path.join(ROOT, 'mutants')
    metas = sorted(glob.glob(os.path.join(mutants_dir, '**', '*.py.meta'), recursive=True))
    if not metas:
        sys.exit('error: no mutants/ results here; run bash scripts/mutation_survey.sh first.')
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
            print(f'- {verdict}: {where} #{n}: {line}')
    print('\nAll files: ' + ', '.join(f'{v} {k}' for k, v in sorted(totals.items())))


if __name__ == '__main__':
    main('--all' in sys.argv[1:])
