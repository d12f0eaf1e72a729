"""Copy tables from results/ into README.md, so the README shows what the aggregator last wrote.

    python -m tools.sync_readme            # rewrite every synced block of README.md
    python -m tools.sync_readme --check    # exit 1, naming each stale block, if README.md is out of date

A synced block is the text between ``<!-- synced from results/cpu/table1.md "By agent" -->`` and
``<!-- end synced -->``: it is replaced by the first Markdown table under the heading ``## By agent`` of that file
(a path relative to the README's folder). Everything outside the markers is left as written.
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
    lines = text.splitlines()
    try:
        start = lines.index(f'## {section}')
    except ValueError:
        raise ValueError(f'{where} has no "## {section}" heading; rebuild it with tools.aggregate') from None
    table = []
    for line in lines[start + 1:]:
        if line.startswith('|'):
            table.append(line)
        elif table or line.startswith('#'):
            break
    if not table:
        raise ValueError(f'{where}: no table under "## {section}"')
    return '\n'.join(table) + '\n'


def synced(readme_text, root=REPO_ROOT):
    """(new README text, the source of each block whose content changed)."""
    stale = []

    def replace(match):
        path, section = match.group('path'), match.group('section')
        full = os.path.join(root, path)
        if not os.path.exists(full):
            raise ValueError(f'{path} (named by a synced block of the README) does not exist; '
                             f'run tools.aggregate to write it')
        with open(full) as f:
            table = section_table(f.read(), section, path)
        if table != match.group('body'):
            stale.append(f'{path} "{section}"')
        return match.group(1) + table + match.group(5)

    return BLOCK.sub(replace, readme_text), stale


def main(argv=None):
    parser = argparse.ArgumentParser(prog='python -m tools.sync_readme', description=__doc__.split('\n\n')[0])
    parser.add_argument('readme', nargs='?', default=os.path.join(REPO_ROOT, 'README.md'))
    parser.add_argument('--check', action='store_true', help='change nothing; exit 1 if a block is stale')
    args = parser.parse_args(argv)
    with open(args.readme) as f:
        text = f.read()
    root = os.path.dirname(os.path.abspath(args.readme))
    try:
        new_text, stale = synced(text, root)
    except ValueError as e:
        raise SystemExit(f'error: {e}')
    if args.check:
        if stale:
            raise SystemExit(f'error: {args.readme} is out of date for {", ".join(stale)}; '
                             f'run python -m tools.sync_readme')
        print(f'{args.readme}: every synced block is up to date')
        return 0
    if stale:
        write_text_atomic(args.readme, new_text)
    print(f'{args.readme}: {len(stale)} block(s) updated' + (f' ({", ".join(stale)})' if stale else ''))
    return 0


if __name__ == '__main__':
    sys.exit(main())
