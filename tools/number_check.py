"""Every number a results folder's tables print, keyed by the row it sits in: the check that a rebuild keeps them.

    python -m tools.number_check OLD_DIR NEW_DIR     # each number of OLD_DIR's tables that NEW_DIR does not print

A row (of a Markdown table or a CSV) is keyed by the task and preset it names, else by the suite it names, else by
the task of its section or file (``mechanism_<task>.md``); its numbers are the literal numbers of its other cells.
A number is kept when a row of the other folder with the same key prints it (``rows`` compares multisets).
"""

import collections
import csv
import glob
import os
import re
import sys

TASK = re.compile(r'\b(?:point|ant|humanoid)maze-[a-z]+-navigate-v0\b')
NUMBER = re.compile(r'[-+]?\d+(?:\.\d+)?(?:e[-+]?\d+)?')


def _key(cells, fallback):
    tasks = sorted({t for c in cells for t in TASK.findall(c)})
    presets = sorted({c.strip() for c in cells if c.strip() in ('cpu', 'cpu_long', 'none', 'paper')}
                     | {p for c in cells for p in re.findall(r'\((cpu|cpu_long)\)', c)})
    suites = sorted({c.split()[-1] for c in cells
                     if re.fullmatch(r'(\d+ )?(point|ant|humanoid)maze( tasks)?', c.strip())
                     } | {m for c in cells for m in re.findall(r'\ball \d+ ((?:point|ant)maze) tasks', c)})
    return '|'.join(tasks or suites or [fallback]) + '@' + ','.join(presets)


def _numbers(cells):
    out = []
    for c in cells:
        out += NUMBER.findall(TASK.sub('', c).replace('x 100k', '').replace('D_high', '').replace('D_low', ''))
    return [n.lstrip('+') for n in out]


def rows(folder):
    """[(file, key, [numbers])] of every table row of the folder's .md and .csv files (README.md and
    provenance.md left out)."""
    out = []
    for path in sorted(glob.glob(os.path.join(folder, '*.md')) + glob.glob(os.path.join(folder, '*.csv'))):
        name = os.path.basename(path)
        if name in ('README.md', 'provenance.md'):
            continue
        m = re.match(r'mechanism_(.+)\.md$', name)
        fallback = f'{m.group(1)}-navigate-v0' if m else ''
        with open(path, newline='') as f:
            lines = f.read().splitlines()
        if name.endswith('.csv'):
            table = list(csv.reader(line for line in lines if not line.startswith('#')))
            kept = [i for i, h in enumerate(table[0]) if not h.startswith('agent.')]  # a setting, not a result
            out += [(name, _key(r, fallback), _numbers([r[i] for i in kept if i < len(r)])) for r in table[1:]]
            continue
        section = fallback
        for line in lines:
            if line.startswith('## ') and TASK.fullmatch(line[3:].strip()):
                section = line[3:].strip()
            if line.startswith('|') and not set(line) <= set('|-: '):
                cells = [c.strip() for c in line.strip('|').split('|')]
                if not any(c in ('task', 'step', 'column', 'comparison', 'agent') for c in cells[:2]):
                    out.append((name, _key(cells, section), _numbers(cells)))
    return out


def missing(old_rows, new_rows):
    """[(file, key, number)] of each old number no new row with its key prints (as often as the old row)."""
    printed = collections.defaultdict(collections.Counter)
    for _, key, numbers in new_rows:
        printed[key].update(numbers)
        printed['@'].update(numbers)  # a row naming no task nor suite: any row of the folder
    gone = []
    for name, key, numbers in old_rows:
        short = collections.Counter(numbers) - printed[key]
        gone += [(name, key, n) for n in sorted(short.elements())]
    return gone


if __name__ == '__main__':
    lost = missing(rows(sys.argv[1]), rows(sys.argv[2]))
    for item in lost:
        print(*item)
    print(f'{len(lost)} numbers missing')
