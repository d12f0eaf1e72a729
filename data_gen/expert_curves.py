"""Learning curves of expert runs side by side: reward per env step in training and in evaluation.

    python data_gen/expert_curves.py results/experts/humanoid_simba_fall results/experts/humanoid_simba_nofall \
        --out=results/experts/humanoid_curves.png

Each argument is a ``train_expert.py`` run directory (its ``train.csv`` and ``eval.csv``). The reward is
divided by the episode length, so runs whose training episodes end at a fall (``--fall_height``) and runs
that hold actions (``--action_repeat``) share one (log) axis; the x axis is env steps for all. The first
``train.csv`` row of a run is its random-action warm-up, drawn as a dotted line. A run whose episodes end
at a fall earns only the reset's frames in the air (~0.5 a step), not standing.
"""

import argparse
import os
import sys

if __package__ in (None, ''):  # allow `python data_gen/expert_curves.py` from the repo root
    sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from utils.log_utils import read_csv
from utils.files import save_figure


def reward_per_step(run_dir):
    """{'train': [(env step, reward per env step)], 'eval': [...]} of one run directory."""
    curves = {}
    for part, prefix in (('train', 'training'), ('eval', 'evaluation')):
        rows = read_csv(os.path.join(run_dir, f'{part}.csv'))
        curves[part] = [(r['step'], r[f'{prefix}/episode_return'] / r[f'{prefix}/episode_length']) for r in rows
                        if isinstance(r.get(f'{prefix}/episode_length'), (int, float))]
    return curves


def plot(run_dirs, out):
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    import matplotlib.ticker

    fig, axes = plt.subplots(1, 2, figsize=(10, 3.6), sharey=True)
    for run_dir in run_dirs:
        curves, name = reward_per_step(run_dir), os.path.basename(os.path.normpath(run_dir))
        steps, values = zip(*curves['train'])
        line, = axes[0].plot(steps, values, label=name)
        axes[0].axhline(values[0], color=line.get_color(), linestyle=':', linewidth=1)
        if curves['eval']:
            axes[1].plot(*zip(*curves['eval']), marker='o', color=line.get_color(), label=name)
    axes[0].set(title='training (stochastic)', xlabel='env steps', ylabel='reward per env step')
    axes[0].set_yscale('symlog', linthresh=1e-3)  # standing earns ~1 a step, lying ~0: a log axis shows both
    axes[1].set(title='evaluation (deterministic, 50 episodes)', xlabel='env steps')
    axes[0].legend(fontsize=8)
    for ax in axes:  # 100k, not 100000: six-digit ticks run into each other
        ax.xaxis.set_major_formatter(matplotlib.ticker.FuncFormatter(lambda x, _: f'{x / 1000:g}k'))
    fig.tight_layout()
    os.makedirs(os.path.dirname(os.path.abspath(out)), exist_ok=True)
    save_figure(fig, out, dpi=120)
    plt.close(fig)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('run_dirs', nargs='+', help='train_expert.py run directories (train.csv, eval.csv)')
    parser.add_argument('--out', required=True, help='the figure to write (.png)')
    args = parser.parse_args(argv)
    for run_dir in args.run_dirs:
        if not os.path.exists(os.path.join(run_dir, 'train.csv')):
            parser.error(f'{run_dir} has no train.csv: pass a directory written by data_gen/train_expert.py')
    plot(args.run_dirs, args.out)
    print(f'wrote {args.out}')


if __name__ == '__main__':
    main()
