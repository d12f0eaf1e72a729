"""QRL's IQE quasimetric: the masked-max interval union against sorting, printed as Markdown.

    python bench/iqe_bench.py                    # CPU preset and paper-scale batch
    python bench/iqe_bench.py --reps=50

Two measurements, each a ratio of two numbers taken in this process:
  1. one IQE distance with its gradient, ``(batch, 512)`` latents in groups of 8, computed with
     ``utils.losses.interval_union_length`` (masked max) and ``interval_union_length_sorted``;
  2. a whole QRL update (value + dual, latent dynamics, DDPG+BC actor; five IQE calls) at the CPU
     preset with each of the two, on random PointMaze-shaped batches.
Both variants give the same values and gradients (``tests/test_baselines.py``); only time differs.
"""

import os
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402
from absl import app, flags  # noqa: E402

import utils.losses as losses  # noqa: E402
from agents.qrl import QRLAgent, get_config  # noqa: E402
from utils.presets import apply_agent_preset  # noqa: E402

FLAGS = flags.FLAGS
flags.DEFINE_integer('reps', 30, 'Timed calls per measurement (after one compile call).')
flags.DEFINE_list('batches', ['256', '1024'], 'Batch sizes for the IQE op timing (256: CPU preset, 1024: paper).')

VARIANTS = {'masked max': losses.interval_union_length, 'sorted': losses.interval_union_length_sorted}


def seconds_per_call(fn, *args):
    jax.block_until_ready(fn(*args))  # compile
    t0 = time.perf_counter()
    for _ in range(FLAGS.reps):
        out = fn(*args)
    jax.block_until_ready(out)
    return (time.perf_counter() - t0) / FLAGS.reps


def iqe_op_seconds(union, batch, latent_dim=512, k=8):
    rng = np.random.default_rng(0)
    x, y = (jnp.asarray(rng.normal(size=(batch, latent_dim)), jnp.float32) for _ in range(2))
    shape = (batch, latent_dim // k, k)

    def loss(a, b):
        return union(a.reshape(shape), b.reshape(shape)).mean(-1).sum()

    return seconds_per_call(jax.jit(jax.value_and_grad(loss, argnums=(0, 1))), x, y)


def qrl_update_seconds(union):
    """One QRL update at the CPU preset, with ``union`` as IQE's interval union (traced anew)."""
    losses.interval_union_length = union  # iqe_components looks the name up when it is traced
    try:
        config = get_config()
        apply_agent_preset('cpu', config)
        rng = np.random.default_rng(0)
        batch = {k: jnp.asarray(rng.uniform(-1, 1, (config.batch_size, 2)), jnp.float32)
                 for k in ('observations', 'next_observations', 'value_goals', 'actor_goals', 'actions')}
        agent = QRLAgent.create(0, batch['observations'][:1], batch['actions'][:1], config)
        return seconds_per_call(jax.jit(lambda a, b: a.update(b)[0]), agent, batch)
    finally:
        losses.interval_union_length = VARIANTS['masked max']


def main(_):
    print(f'# IQE interval union: masked max vs sorting ({jax.devices()[0].device_kind}, '
          f'{os.cpu_count()} cores, {FLAGS.reps} calls each)\n')
    print('| measurement | masked max (ms) | sorted (ms) | speed-up |')
    print('| --- | --- | --- | --- |')
    rows = [(f'IQE distance + gradient, batch {b}', lambda u, b=int(b): iqe_op_seconds(u, b)) for b in FLAGS.batches]
    rows.append(('QRL update, CPU preset (batch 256, 2x256, latent 512)', qrl_update_seconds))
    for name, measure in rows:
        masked, sorted_ = (measure(union) for union in VARIANTS.values())
        print(f'| {name} | {masked * 1e3:.2f} | {sorted_ * 1e3:.2f} | {sorted_ / masked:.2f}x |')


if __name__ == '__main__':
    app.run(main)
