"""Copy tables from results/ into README.md, so the README shows what the results layer last wrote.

    python -m tools.sync_readme            # rewrite every synced block of README.md
    python -m tools.sync_readme --check    # exit 1, naming each stale block, if README.md is out of date

A synced block is the text between ``<!-- synced from results/cpu/table3.md "Per seed" -->`` and
``<!-- end synced -->``: the first Markdown table under ``## Per seed`` of that file (relative to the README).
"""

import argparse
import os
import re
import sys

from tools.runs import REPO_ROOT
from utils.files import write_text_atomic

BLOCK = re.compile(r'(<!-- synced from (?P<path>\S+) "(?P<section>[^"]+)" -->\n)(?P<body>.*?)(<!-- end synced -->)',
                   re.DOTALL)


def section_table(text, section, where):
    """The first Markdown table (consecutive lines starting with '|') under ``## section``."""
    if f'\n## {section}\n' not in f'\n{text}':
        raise ValueError(f'{where} has no "## {section}" heading; rebuild it with tools.aggregate')
    lines = f'\n{text}'.split(f'\n## {section}\n', 1)[1].split('\n## ', 1)[0].splitlines()
    table = [line for line in lines if line.startswith('|')]
    if not table:
        raise ValueError(f'{where}: no table under "## {section}"')
    return '\n'.join(table) + '\n'


def synced(readme_text, root=REPO_ROOT):
    """(new README text, the source of each block whose content changed)."""
    stale = []

    def replace(match):
        path, section = match.group('path'), match.group('section')
        if not os.path.exists(os.path.join(root, path)):
            raise ValueError(f'{path} (named by a synced block of the README) does not exist; run tools.aggregate '
                             'to write it')
        with open(os.path.join(root, path)) as f:
            table = section_table(f.read(), section, path)
        stale.extend([f'{path} "{section}"'] if table != match.group('body') else [])
        return match.group(1) + table + match.group(5)

    return BLOCK.sub(replace, readme_text), stale


def main(argv=None):
    parser = argparse.ArgumentParser(prog='python -m tools.sync_readme', description=__doc__.split('\n\n')[0])
    parser.add_argument('readme', nargs='?', default=os.path.join(REPO_ROOT, 'README.md'))
    parser.add_argument('--check', action='store_true', help='change nothing; exit 1 if a block is stale')
    args = parser.parse_args(argv)
    with open(args.readme) as f:
        text = f.read()
    try:
        new_text, stale = synced(text, os.path.dirname(os.path.abspath(args.readme)))
    except ValueError as e:
        raise SystemExit(f'error: {e}')
    if args.check and stale:
        raise SystemExit(f'error: {args.readme} is out of date for {", ".join(stale)}; run python -m tools.sync_readme')
    if stale and not args.check:
        write_text_atomic(args.readme, new_text)
    print(f'{args.readme}: ' + ('every synced block is up to date' if not stale else
                                f'{len(stale)} block(s) updated ({", ".join(stale)})'))
    return 0


if __name__ == '__main__':
    sys.exit(main())
