"""Bit-for-bit identity of training across a refactor: three tiny runs and a manifest of what they wrote.

    python scripts/identity_check.py --write results/identity_tiny.json   # before a change
    python scripts/identity_check.py --check results/identity_tiny.json   # after it: exit 1 on any difference

The runs (tiny preset, XLA's default optimisation level, on two small seeded pointmaze-medium files made
here): HIQL, DreamHIQL, and HIQL with ``--num_seeds=2``. The manifest holds, per run directory, the sha256
of ``train.csv`` and ``eval.csv`` without their time columns, and of every parameter array of the final
``params_<step>.msgpack`` and of the rolling checkpoint's agent. Numbers are only comparable on one machine
and one set of package versions (requirements-lock.txt)."""

import argparse
import csv
import hashlib
import io
import json
import os
import subprocess
import sys
import tempfile

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)

RUNS = {  # name -> main.py arguments beyond the shared ones
    'hiql': ['--agent=agents/hiql.py'],
    'dream_hiql': ['--agent=agents/dream_hiql.py'],
    'hiql_2seeds': ['--agent=agents/hiql.py', '--num_seeds=2'],
}


def make_datasets(directory):
    from data_gen.generate_locomaze import generate
    for name, noise, seed in (('pointmaze-medium-navigate-v0', 0.5, 0), ('pointmaze-medium-navigate_noise30-v0', 30.0, 1)):
        generate('pointmaze-medium-v0', 'navigate', noise, 10, 101, seed=seed,
                 save_path=os.path.join(directory, f'{name}.npz'), progress=False)


def csv_digest(path):
    """sha256 of a CSV log's rows with the ``time/`` columns left out (they are wall-clock seconds)."""
    with open(path, newline='') as f:
        rows = list(csv.reader(f))
    keep = [i for i, name in enumerate(rows[0]) if not name.startswith('time/')]
    out = io.StringIO()
    csv.writer(out, lineterminator='\n').writerows([[row[i] for i in keep] for row in rows])
    return hashlib.sha256(out.getvalue().encode()).hexdigest()


def tree_digests(tree, prefix=''):
    """``{path: sha256 of dtype, shape and bytes}`` of every array leaf of a nested dict."""
    import numpy as np
    if isinstance(tree, dict):
        out = {}
        for key in sorted(tree):
            out.update(tree_digests(tree[key], f'{prefix}/{key}'))
        return out
    array = np.asarray(tree)
    return {prefix: hashlib.sha256(f'{array.dtype}{array.shape}'.encode() + array.tobytes()).hexdigest()}


def run_manifest(run_dir):
    from tests.helpers import agent_params, checkpoint_state, read_run_file, run_files
    (final,) = run_files(run_dir, 'params_*.msgpack')
    return {'train.csv': csv_digest(os.path.join(run_dir, 'train.csv')),
            'eval.csv': csv_digest(os.path.join(run_dir, 'eval.csv')),
            os.path.basename(final): tree_digests(agent_params(read_run_file(final))),
            'checkpoint': tree_digests(agent_params(checkpoint_state(run_dir)))}


def build(work):
    data, save = os.path.join(work, 'data'), os.path.join(work, 'runs')
    os.makedirs(data)
    make_datasets(data)
    env = {k: v for k, v in os.environ.items() if k != 'XLA_FLAGS'}
    manifest = {}
    for name, extra in RUNS.items():
        cmd = [sys.executable, 'main.py', '--preset=tiny', f'--dataset_dir={data}', f'--save_dir={save}',
               f'--run_group={name}', '--eval_num_envs=2', '--progress=False', *extra]
        subprocess.run(cmd, cwd=ROOT, env=env, check=True, stdout=subprocess.DEVNULL)
        group = os.path.join(save, name)
        for run_dir in sorted(os.listdir(group)):
            manifest[f'{name}/{run_dir}'] = run_manifest(os.path.join(group, run_dir))
    return manifest


def differences(old, new, path=''):
    if isinstance(old, dict) and isinstance(new, dict):
        return [d for key in sorted(set(old) | set(new)) for d in differences(old.get(key), new.get(key), f'{path}/{key}')]
    return [] if old == new else [path]


def main():
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    mode = parser.add_mutually_exclusive_group(required=True)
    mode.add_argument('--write', help='write the manifest to this JSON file')
    mode.add_argument('--check', help='compare with this JSON manifest; exit 1 on a difference')
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as work:
        manifest = build(work)
    if args.write:
        from utils.files import write_text_atomic
        write_text_atomic(args.write, json.dumps(manifest, indent=1, sort_keys=True) + '\n')
        print(f'{args.write}: {len(manifest)} run directories')
        return
    with open(args.check) as f:
        found = differences(json.load(f), manifest)
    runs = len(manifest)
    print('\n'.join(['identical: ' + ', '.join(sorted(manifest))] if not found else
                    [f'differs: {p}' for p in found]) + f'\n({runs} run directories compared)')
    sys.exit(1 if found else 0)


if __name__ == '__main__':
    main()
