"""The datasets of the paper (one near-expert and one suboptimal file per maze) and the commands that make them.

``data_gen/commands.sh`` is rendered from this table (``python data_gen/paper_datasets.py > data_gen/commands.sh``;
``tests/test_experts.py`` checks that the two agree), so the file names always follow
``envs.env_utils.dataset_name_for`` and the episode counts follow OGBench's ``commands.sh``:

| maze datasets | episodes x stored rows | near-expert noise | suboptimal noise |
| --- | --- | --- | --- |
| pointmaze-{medium,large,teleport} | 1000 x 1001 | 0.5 | 30 |
| pointmaze-giant | 500 x 2001 | 0.5 | 30 |
| antmaze-{medium,large,teleport} | 1000 x 1001 | 0.2 | 2 |
| antmaze-giant | 500 x 2001 | 0.2 | 2 |
| humanoidmaze-{medium,large} | 1000 x 2001 | 0.2 | 2 |
| humanoidmaze-giant | 1000 x 4001 | 0.2 | 2 |

Near-expert files get OGBench's plain name (``<env>-<maze>-navigate-v0.npz``), suboptimal ones the
noise tag (``<env>-<maze>-navigate_noise<sigma>-v0.npz``). Each command has its own ``--seed`` (its
position in the table), so the near-expert and the suboptimal file of a maze do not share their
cell choices and noise draws.

``python data_gen/paper_datasets.py --missing NAME...`` prints, one per line, the commands that make
those of the named datasets whose file is not there yet (nothing when all are), e.g. to run them
two at a time: ``... --missing pointmaze-large-navigate-v0 ... | xargs -P 2 -I{} sh -c {}``.
``--record NAME...`` writes the sha256 of the named files (train and -val) to
``results/datasets/checksums.sha256``; ``--verify NAME...`` compares the files here with it (``same``,
``differs``: a warning, or ``unrecorded``), so a regenerated file is known to be the committed runs' own.
"""

import os
import sys

if __package__ in (None, ''):  # allow `python data_gen/paper_datasets.py` from the repo root
    sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from envs.env_utils import DEFAULT_DATASET_DIR, DEFAULT_NOISE, EXPERTS, SUBOPTIMAL_NOISE, dataset_name_for, navigate_size

MAZES = dict(pointmaze=('medium', 'large', 'giant', 'teleport'), antmaze=('medium', 'large', 'giant', 'teleport'),
             humanoidmaze=('medium', 'large', 'giant'))
NOISE = {body: (DEFAULT_NOISE[body], SUBOPTIMAL_NOISE[body]) for body in MAZES}  # (near-expert, suboptimal)

EXPERT_COMMANDS = dict(
    ant=('python data_gen/train_expert.py --env_name=online-ant-xy-v0 --train_steps=400000 --train_interval=1 '
         '--eval_interval=100000 --eval_episodes=50 --save_interval=400000 --save_dir=experts/ant'),
    humanoid=('python data_gen/train_expert.py --env_name=online-humanoid-xy-v0 --train_steps=40000000 '
              '--train_interval=4 --eval_interval=500000 --eval_episodes=50 --save_interval=40000000 '
              '--checkpoint_interval=500000 --agent.value_hidden_dims="(1024, 1024, 1024)" --agent.layer_norm=True '
              '--agent.min_q=False --save_dir=experts/humanoid'),
)


def episodes_and_length(body, maze):
    """OGBench's navigate sizes: (train episodes, stored rows per episode)."""
    return navigate_size(body, maze)


def paper_datasets():
    """[(dataset name, generate_locomaze keyword dict)] in table order, near-expert before suboptimal."""
    out = []
    for body, mazes in MAZES.items():
        for maze in mazes:
            env_name = f'{body}-{maze}-v0'
            episodes, length = episodes_and_length(body, maze)
            for kind, noise in zip(('near_expert', 'suboptimal'), NOISE[body]):
                name = dataset_name_for(env_name, 'navigate', None if kind == 'near_expert' else noise)
                spec = dict(env_name=env_name, dataset_type='navigate', noise=noise, num_episodes=episodes,
                            max_episode_steps=length, seed=len(out),
                            save_path=f'{DEFAULT_DATASET_DIR}/{name}.npz')
                if body in EXPERTS:
                    spec['restore_path'], spec['restore_epoch'] = EXPERTS[body]
                out.append((name, spec))
    return out


def command(spec):
    keys = ('env_name', 'dataset_type', 'noise', 'num_episodes', 'max_episode_steps', 'restore_path', 'restore_epoch',
            'seed', 'save_path')
    parts = [f'--{k}={spec[k]:g}' if isinstance(spec[k], float) else f'--{k}={spec[k]}' for k in keys if k in spec]
    return 'python data_gen/generate_locomaze.py ' + ' '.join(parts)


def render_commands_sh():
    lines = [
        '#!/usr/bin/env bash',
        '# Every dataset of the paper, one command each (rendered by `python data_gen/paper_datasets.py`; edit that',
        '# file, not this one). Run groups by name from the repo root, e.g.',
        '#   bash data_gen/commands.sh point            # PointMaze: no expert needed, ~1.5 min per file on one core',
        '#   bash data_gen/commands.sh expert_ant ant   # train the ant expert (~1-2 h on 2 cores), then AntMaze',
        '# Groups: expert_ant, expert_humanoid, point, ant, humanoid. The humanoid expert needs 40M env steps',
        '# (10M updates of a 1024-wide critic): GPU work, about two weeks of CPU time (see data_gen/README.md).',
        '# PY overrides the interpreter (default .venv/bin/python).',
        'set -euo pipefail',
        'cd "$(dirname "$0")/.."',
        'PY=${PY:-.venv/bin/python}',
        '',
    ]
    groups = dict(expert_ant=[EXPERT_COMMANDS['ant']], expert_humanoid=[EXPERT_COMMANDS['humanoid']],
                  point=[], ant=[], humanoid=[])
    for name, spec in paper_datasets():
        groups[spec['env_name'].split('maze')[0]].append(command(spec))
    for group, commands in groups.items():
        lines.append(f'{group}() {{')
        lines += [f'  $PY {c.removeprefix("python ")}' for c in commands]
        lines += ['}', '']
    lines += [
        'if [ $# -eq 0 ]; then',
        '  echo "usage: bash data_gen/commands.sh GROUP... (groups: ' + ' '.join(groups) + ')" >&2',
        '  exit 2',
        'fi',
        'for group in "$@"; do',
        '  case "$group" in',
        '    ' + '|'.join(groups) + ') "$group" ;;',
        '    *) echo "unknown group: $group (groups: ' + ' '.join(groups) + ')" >&2; exit 2 ;;',
        '  esac',
        'done',
    ]
    return '\n'.join(lines) + '\n'


def missing_commands(names):
    """Commands (with ``.venv/bin/python`` when present) that make those ``names`` whose file is missing."""
    specs = dict(paper_datasets())
    unknown = [n for n in names if n not in specs]
    if unknown:
        raise SystemExit(f'error: not a dataset of the paper: {" ".join(unknown)} '
                         f'(known: {" ".join(specs)})')
    python = '.venv/bin/python' if os.path.exists('.venv/bin/python') else sys.executable
    return [python + command(specs[n]).removeprefix('python') for n in names
            if not os.path.exists(os.path.expanduser(specs[n]['save_path']))]


CHECKSUMS = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), 'results', 'datasets',
                         'checksums.sha256')


def _files(names):
    """(file name, path) of each named dataset's train and -val files that exist."""
    specs = dict(paper_datasets())
    unknown = [n for n in names if n not in specs]
    if unknown:
        raise SystemExit(f'error: not a dataset of the paper: {" ".join(unknown)} (known: {" ".join(specs)})')
    out = []
    for n in names:
        path = os.path.expanduser(specs[n]['save_path'])
        for p in (path, path.removesuffix('.npz') + '-val.npz'):
            if os.path.exists(p):
                out.append((os.path.basename(p), p))
    return out


def sha256(path):
    from utils.files import sha256_file
    return sha256_file(path)


def read_checksums(path=CHECKSUMS):
    if not os.path.exists(path):
        return {}
    with open(path) as f:
        return {name: digest for digest, name in (line.split() for line in f if line.strip())}


def record_checksums(names, path=CHECKSUMS):
    """Add (or replace) the sha256 of the named datasets' files in ``results/datasets/checksums.sha256``."""
    table = read_checksums(path)
    table.update({name: sha256(p) for name, p in _files(names)})
    from utils.files import write_text_atomic
    write_text_atomic(path, ''.join(f'{digest}  {name}\n' for name, digest in sorted(table.items())))


def verify_checksums(names, path=CHECKSUMS):
    """[(file name, 'same' | 'differs' | 'unrecorded')] for the named datasets' files present here.

    The generator is seeded and gives the same bytes on the same machine. A collection driven by a
    neural expert (ant, humanoid) can still differ on another machine: XLA compiles the expert's
    network for the host CPU's vector instructions, and the float differences grow over an episode.
    """
    table = read_checksums(path)
    return [(name, 'unrecorded' if name not in table else ('same' if sha256(p) == table[name] else 'differs'))
            for name, p in _files(names)]


if __name__ == '__main__':
    if sys.argv[1:2] == ['--missing']:
        for line in missing_commands(sys.argv[2:]):
            print(line)
    elif sys.argv[1:2] == ['--record']:
        record_checksums(sys.argv[2:])
    elif sys.argv[1:2] == ['--verify']:
        for name, state in verify_checksums(sys.argv[2:]):
            print(f'{state:10s} {name}', file=sys.stderr if state == 'differs' else sys.stdout)
            if state == 'differs':
                print(f'warning: {name} differs from the file the committed runs used (results/datasets/'
                      'checksums.sha256): runs on it are not bit-comparable to them (see data_gen/paper_datasets.py).',
                      file=sys.stderr)
    else:
        sys.stdout.write(render_commands_sh())
