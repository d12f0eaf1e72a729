"""Rebuild results/cpu's tables, figures and mechanism tables from its committed run logs, into another folder.

    python -m tools.rebuild /tmp/rebuild
    diff -r -x runs -x README.md /tmp/rebuild results/cpu    # no output: the code reproduces every committed file

The calls are ``export_tables``'s of ``scripts/sweeps/cpu_results.sh``; each file's header keeps the command and
commit the committed file records, so a byte diff shows exactly what the code computes differently.
"""

import contextlib
import glob
import os
import re
import shlex
import sys

from tools import aggregate, mechanism
from tools.runs import REPO_ROOT

SOURCE = 'results/cpu'  # relative to the repository root, as the recorded commands name it
RUNS = f'{SOURCE}/runs'
# (roots, --table names, other flags) of each call
CALLS = [([f'{RUNS}/table1_cpu', f'{RUNS}/table3_cpu'], ['table3', 'table1', 'curves', 'figs45'], [])] + [
    ([f'{RUNS}/{name}_cpu', f'{RUNS}/table1_cpu'], [name], ['--seeds=0,1,2', '--groups_csv='])
    for name in ('fig3', 'fig6', 'table2', 'ablation')] + [
    ([f'{RUNS}/long_cpu_long', f'{RUNS}/table1_cpu'], ['long'], ['--seeds=0,1,2', '--groups_csv='])]


def recorded_commit(name):
    """The commit that the committed ``<name>.md`` names in its header."""
    with open(os.path.join(REPO_ROOT, SOURCE, f'{name}.md')) as f:
        return re.search(r'^Commit: `([^`]*)`$', f.read(), re.MULTILINE).group(1)


def rebuild(out_dir, only=None):
    """Every aggregate call and mechanism table into ``out_dir``; ``only``: these ``--table`` names, 'mechanism'."""
    out_dir = os.path.abspath(out_dir)
    with contextlib.chdir(REPO_ROOT):  # the recorded commands name the runs from the repository root
        for roots, names, flags in CALLS:
            chosen = [n for n in names if only is None or n in only]
            if chosen:
                recorded = shlex.join(['python', '-m', 'tools.aggregate', *roots, f'--out_dir={SOURCE}',
                                       f'--table={",".join(names)}', *flags])
                aggregate.main(roots + [f'--out_dir={out_dir}', f'--table={",".join(chosen)}'] + flags,
                               recorded=(recorded, recorded_commit(names[0])))
        if only is None or 'mechanism' in only:
            for first in sorted(glob.glob(f'{RUNS}/table1_cpu/*__dream_hiql__sd0')):
                task = os.path.basename(first).split('__')[0]
                out = os.path.join(out_dir, f'mechanism_{task.removesuffix("-navigate-v0")}.md')
                mechanism.main(sorted(glob.glob(f'{RUNS}/table1_cpu/{task}__dream_hiql__sd*')) + [f'--out={out}'])


if __name__ == '__main__':
    if len(sys.argv) != 2:
        raise SystemExit('usage: python -m tools.rebuild OUT_DIR')
    rebuild(sys.argv[1])
