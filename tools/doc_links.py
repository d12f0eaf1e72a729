"""Check the repository's Markdown links: every relative link names a file that exists, and every
``#anchor`` names a heading of its target, spelled as GitHub renders heading ids.

Web links (``https:``, ``mailto:``...) are not fetched. Links inside fenced code blocks are not links.

    python -m tools.doc_links          # prints each broken link; exit status 1 if there is one
"""

import argparse
import functools
import os
import re
import sys

from tools.runs import REPO_ROOT

SKIP_DIRS = {'.git', '.venv', 'venv', 'node_modules', '__pycache__', '.pytest_cache',
             'mutants'}  # mutants/: the mutation survey's copy of the tree (docs/mutation.md)
FENCE = re.compile(r'^(```|~~~).*?^\1', re.S | re.M)
LINK = re.compile(r'\[[^\]]*\]\(([^)\s]+)(?:\s+"[^"]*")?\)')
HEADING = re.compile(r'^#{1,6}\s+(.*?)\s*#*\s*$', re.M)
SCHEME = re.compile(r'^[a-zA-Z][a-zA-Z0-9+.-]*:')


def markdown_files(root=REPO_ROOT):
    """Every ``.md`` file under root, outside hidden and environment folders, sorted."""
    found = []
    for folder, dirs, files in os.walk(root):
        dirs[:] = sorted(d for d in dirs if d not in SKIP_DIRS and not d.startswith('.'))
        found += [os.path.join(folder, f) for f in sorted(files) if f.endswith('.md')]
    return found


def without_code(text):
    """The text with fenced code blocks removed (their brackets and hashes are code, not Markdown)."""
    return FENCE.sub('', text)


def heading_id(title):
    """GitHub's id for a heading: lower case, punctuation dropped (``_`` and ``-`` kept), spaces to ``-``."""
    return re.sub(r'[^\w\- ]', '', title.strip().lower()).replace(' ', '-')


def anchors(text):
    """The ids of a Markdown text's headings; a repeated id gets GitHub's ``-1``, ``-2``... suffixes."""
    seen, ids = {}, set()
    for title in HEADING.findall(without_code(text)):
        base = heading_id(title)
        count = seen.get(base, 0)
        seen[base] = count + 1
        ids.add(base if count == 0 else f'{base}-{count}')
    return ids


@functools.lru_cache(maxsize=None)
def file_anchors(path):
    """The heading ids of the Markdown file at path, read once however many links point into it."""
    with open(path, encoding='utf-8') as f:
        return frozenset(anchors(f.read()))


def broken_links(path):
    """``(link, why)`` for each relative link of the Markdown file at path that leads nowhere."""
    with open(path, encoding='utf-8') as f:
        text = f.read()
    broken = []
    for target in LINK.findall(without_code(text)):
        if SCHEME.match(target):
            continue
        file_part, _, anchor = target.partition('#')
        dest = os.path.normpath(os.path.join(os.path.dirname(path), file_part)) if file_part else path
        if not os.path.exists(dest):
            broken.append((target, f'no file {os.path.relpath(dest, os.path.dirname(path))}'))
        elif anchor and dest.endswith('.md') and anchor not in file_anchors(dest):
            broken.append((target, f'no heading with id "{anchor}"'))
    return broken


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--root', default=REPO_ROOT, help='repository root to check')
    args = parser.parse_args(argv)
    problems = [(p, link, why) for p in markdown_files(args.root) for link, why in broken_links(p)]
    for path, link, why in problems:
        print(f'{os.path.relpath(path, args.root)}: broken link ({link}): {why}')
    if not problems:
        print('every relative Markdown link resolves')
    return 1 if problems else 0


if __name__ == '__main__':
    sys.exit(main())
