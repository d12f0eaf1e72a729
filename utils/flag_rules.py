"""tools/aggregate.py's argument bounds, kept here only until they move into its argparse ``type=`` functions
(``utils.flag_defs.arg_type``, as tools/sweep.py does); then this module goes."""

import os

from utils.flag_defs import SEED_MAX, Bounds

AGGREGATE_ROOTS = dict(roots=Bounds('custom', test=lambda v: len(v) > 0 and all(os.path.isdir(p) for p in v),
                                    words='existing directories',
                                    fix='directories that hold run directories, e.g. results/cpu/runs/table1_cpu'))
AGGREGATE = dict(out_dir=Bounds('writable_dir'), reps=Bounds('integer', 100, fix='the default is 10000'),
                 bootstrap_seed=Bounds('integer', 0, SEED_MAX))
ENTRY_POINTS = {'tools/aggregate.py': ('python -m tools.aggregate', (('', AGGREGATE_ROOTS), ('--', AGGREGATE)))}
