"""DreamHIQL's logged mechanism metrics over runs, from their ``train.csv`` (``tools.frame.MECHANISM``).

    python -m tools.mechanism RUN_DIR [RUN_DIR ...]               # mean ± std over the runs at their last common step
    python -m tools.mechanism RUN_DIR [RUN_DIR ...] --final=r_high  # one number (scripts/sweeps/ablation.sh's R)

The per-task tables along training are ``mechanism.md`` of ``python -m tools.aggregate`` / ``tools.rebuild``.
"""

import sys

from tools.frame import MECHANISM, load_frame
from tools.render import common_steps, metrics_at
from utils.validation import OneLineArgumentParser

NAMES = {c.rsplit('/', 1)[1]: c for c in MECHANISM}


def main(argv=None):
    parser = OneLineArgumentParser(prog='python -m tools.mechanism', description=__doc__.split('\n\n')[0])
    parser.add_argument('run_dirs', nargs='+', help='DreamHIQL run directories (each with train.csv)')
    parser.add_argument('--final', default=None, choices=sorted(NAMES), help="print only this metric's mean over the "
                        'runs at their last common step, 3 decimals (r_high: the novelty=constant ablation\'s R)')
    args = parser.parse_args(sys.argv[1:] if argv is None else argv)
    frame = load_frame(args.run_dirs)
    bad = sorted(set(frame.path[frame.status != 'finished']))
    if bad:
        raise SystemExit(f'error: not finished: {", ".join(bad)} (only finished runs are read)')
    common = common_steps(frame, sorted(set(frame.path)), MECHANISM[0])
    if not common:
        raise SystemExit(f'error: the runs share no logged step of {MECHANISM[0]} (only DreamHIQL runs log it)')
    (step, values), = metrics_at(frame, sorted(set(frame.path)), [max(common)], list(MECHANISM))
    if args.final:
        text = f'{values[NAMES[args.final]][0]:.3f}'
    else:
        text = f'step {step:g}, {frame.path.nunique()} run(s): ' + ', '.join(
            f'{k} {values[c][0]:.3g} ± {values[c][1]:.2g}' for k, c in NAMES.items() if c in values)
    print(text)
    return text


if __name__ == '__main__':
    main()
