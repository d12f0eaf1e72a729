"""Training and evaluation throughput, printed as a Markdown table.

    python bench/bench.py                        # CPU preset and paper scale, HIQL and DreamHIQL
    python bench/bench.py --scales=cpu --steps=200
    python bench/bench.py --scales=tiny --steps=20 --num_seeds=2   # seconds: a smoke run (scripts/device_check.sh --smoke)

Every comparison is a ratio of two numbers measured in the same process:
  (a) ``host``: the reference loop, one jitted batch and one jitted update per step;
  (b) ``fused``: data on the device and ``steps`` sample-and-update steps in one jitted loop;
  (c) ``vmap8``: 8 seeds as one vmapped agent in the fused loop (seed-updates per second), against
      8 sequential fused runs (= 8 x the fused time per update);
  evaluation episodes per second, one environment at a time vs ``--eval_envs`` in lockstep;
  the fused update's achieved GFLOP/s (XLA's flop count of one update x updates per second) next
  to a float32 matmul's GFLOP/s measured in the same run (the practical limit); peak memory.
Data is synthetic (random walks in the dataset layout), so no dataset file is needed.
"""

import os
import resource
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402
from absl import flags  # noqa: E402

from agents import agents  # noqa: E402
from agents.dream_hiql import get_config as dream_config  # noqa: E402
from agents.hiql import get_config as hiql_config  # noqa: E402
from envs.env_utils import make_env  # noqa: E402
from utils.files import atomic_output  # noqa: E402
from utils.data_setup import assemble  # noqa: E402
from utils.datasets import Dataset, to_layout  # noqa: E402
from utils.evaluation import evaluate  # noqa: E402
from utils.presets import apply_agent_preset  # noqa: E402
from utils.train_loop import fused_updates, fused_updates_seeds, host_update_steps, sample_batch, stack_seeds  # noqa: E402
from utils import flag_defs as fd  # noqa: E402
from utils.validation import run_absl  # noqa: E402

FLAGS = flags.FLAGS
SCALES = ('cpu', 'paper', 'tiny')
fd.items('scales', ['cpu', 'paper'], SCALES, 'cpu (the CPU preset), paper (batch 1024, 3x512) and/or tiny (the '
         'tiny preset: a smoke run).')
fd.items('agents', ['hiql', 'dream_hiql'], ('hiql', 'dream_hiql'), 'Agents to time.')
fd.integer('steps', 100, 'Updates per timing at the CPU preset (paper scale uses steps // 10).', 2)
fd.integer('eval_episodes', 50, 'Episodes for the batched evaluation timing (sequential uses 1/10).', 1)
fd.integer('eval_envs', 50, 'Environment instances in lockstep.', 1, 512,
           fix='50 (the default) fills the batched policy call')
fd.integer('num_seeds', 8, 'Seeds in the vmapped timing.', 1)
fd.integer('obs_dim', 2, 'Observation size of the synthetic data (2 = PointMaze, 29 = AntMaze).', 2)
fd.integer('matmul_size', 2048, 'Side of the square float32 matmul that measures the practical peak '
           '(8192 on a GPU: 2048 is too small to fill one).', 16, 32768)
fd.text('csv_path', None, 'Also write the training rows (and the evaluation timing) to this CSV file.', 'writable_file')
CSV_FIELDS = ('agent', 'scale', 'batch', 'steps', 'host', 'fused', 'vmap', 'num_seeds', 'gflops', 'matmul_gflops')


def synthetic_dataset(num_episodes=200, length=501, obs_dim=2, seed=0):
    rng = np.random.default_rng(seed)
    steps = rng.uniform(-0.2, 0.2, (num_episodes, length, obs_dim)).astype(np.float32)
    obs = np.cumsum(steps, axis=1).reshape(-1, obs_dim)
    terminals = np.zeros(num_episodes * length, bool)
    terminals[length - 1::length] = True
    actions = rng.uniform(-1, 1, (num_episodes * length, 2)).astype(np.float32)
    return Dataset(to_layout(dict(observations=obs, actions=actions, terminals=terminals)))


CONFIGS = dict(hiql=hiql_config, dream_hiql=dream_config)  # the agents this benchmark times


def make_config(agent, scale):
    config = CONFIGS[agent]()
    if scale != 'paper':
        apply_agent_preset(scale, config)
    if 'warmup_steps' in config:
        config.warmup_steps = 10  # past the warm-up within the timed steps, so the mixed value is timed
    return config


def timed(fn):
    t0 = time.perf_counter()
    out = jax.block_until_ready(fn())
    return out, time.perf_counter() - t0


def matmul_gflops(n, reps=10):
    a = jnp.ones((n, n), jnp.float32)
    f = jax.jit(lambda x: x @ x)
    jax.block_until_ready(f(a))
    _, t = timed(lambda: [f(a) for _ in range(reps)][-1])
    return 2 * n**3 * reps / t / 1e9


def update_flops(agent, batch):
    compiled = jax.jit(lambda a, b: a.update(b)).lower(agent, batch).compile()
    cost = compiled.cost_analysis()
    cost = cost[0] if isinstance(cost, (list, tuple)) else cost
    return float(cost.get('flops', float('nan')))


def training_setup(agent_name, scale, high, low):
    """(config, sampler, device data, agent) for one agent at one scale, assembled as
    main.py assembles them (D_low is used only by an agent whose config asks for two datasets)."""
    config = make_config(agent_name, scale)
    agent_class = agents[agent_name]
    two = config.get('decoupled_datasets', False)
    td = assemble(config, high, low if two else None, complete_config=getattr(agent_class, 'complete_config', None))
    agent = agent_class.create(0, high['observations'][:1], high['actions'][:1], td.agent_config)
    return td.agent_config, td.sampler, td.data, agent


def seed_stack(agent_name, high, config, num_seeds):
    """``num_seeds`` freshly created agents stacked on a leading axis, and one batch key per seed."""
    seeds = [agents[agent_name].create(s, high['observations'][:1], high['actions'][:1], config)
             for s in range(num_seeds)]
    keys = np.stack([jax.random.PRNGKey(100 + s) for s in range(num_seeds)])
    return stack_seeds(seeds), keys


def bench_training(agent_name, scale, high, low):
    config, sampler, data, agent = training_setup(agent_name, scale, high, low)
    steps = max(2, FLAGS.steps // 10) if scale == 'paper' else FLAGS.steps
    bs = config.batch_size
    key = jax.random.PRNGKey(0)

    host_update_steps(agent, data, key, 0, 2, sampler, bs)  # compile
    _, t_host = timed(lambda: host_update_steps(agent, data, key, 0, steps, sampler, bs)[0])
    fused_updates(agent, data, key, 0, 1, sampler, bs)  # compile (one program for every length)
    _, t_fused = timed(lambda: fused_updates(agent, data, key, 0, steps, sampler, bs)[0])

    stacked, keys = seed_stack(agent_name, high, config, FLAGS.num_seeds)
    fused_updates_seeds(stacked, data, keys, 0, 1, sampler, bs)  # compile
    vsteps = max(2, steps // 4)
    _, t_vmap = timed(lambda: fused_updates_seeds(stacked, data, keys, 0, vsteps, sampler, bs)[0])

    batch = sample_batch(key, data, sampler, bs)
    flops = update_flops(agent, batch)
    fused_rate = steps / t_fused
    return dict(agent=agent_name, scale=scale, batch=bs, steps=steps, host=steps / t_host, fused=fused_rate,
                vmap=FLAGS.num_seeds * vsteps / t_vmap, num_seeds=FLAGS.num_seeds,
                gflops=flops * fused_rate / 1e9), agent


def bench_eval(agent):
    envs = [make_env('pointmaze-medium-v0') for _ in range(FLAGS.eval_envs)]
    n_seq = max(1, FLAGS.eval_episodes // 10)
    evaluate(agent, envs[:1], 1, 1, seed=0)  # compile the single-observation policy call
    evaluate(agent, envs, 1, min(FLAGS.eval_envs, FLAGS.eval_episodes), seed=0)  # and the batched one
    _, t_seq = timed(lambda: evaluate(agent, envs[:1], 1, n_seq, seed=1))
    _, t_bat = timed(lambda: evaluate(agent, envs, 1, FLAGS.eval_episodes, seed=1))
    return n_seq / t_seq, FLAGS.eval_episodes / t_bat


def write_csv(path, rows, peak, eval_rates):
    """One line per (agent, scale) with the figures of the table; the evaluation timing as two extra columns."""
    import csv
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    with atomic_output(path) as tmp, open(tmp, 'w', newline='') as f:
        writer = csv.DictWriter(f, fieldnames=CSV_FIELDS + ('eval_seq_eps', 'eval_lockstep_eps'))
        writer.writeheader()
        for r in rows:
            writer.writerow({**{k: r[k] for k in CSV_FIELDS if k in r}, 'matmul_gflops': peak,
                             'eval_seq_eps': eval_rates[0], 'eval_lockstep_eps': eval_rates[1]})


def main(_):
    device = jax.devices()[0]
    print(f'# Benchmark on {device.platform} ({device.device_kind}), {os.cpu_count()} CPU cores, jax {jax.__version__}')
    high = synthetic_dataset(obs_dim=FLAGS.obs_dim)
    low = synthetic_dataset(obs_dim=FLAGS.obs_dim, seed=1)
    peak = matmul_gflops(FLAGS.matmul_size)
    rows, eval_agent = [], None
    for scale in FLAGS.scales:
        for name in FLAGS.agents:
            row, agent = bench_training(name, scale, high, low)
            rows.append(row)
            if eval_agent is None and name == 'hiql':
                eval_agent = agent
            print(f'measured {name} {scale}', file=sys.stderr, flush=True)
    print(f'\nfloat32 matmul ({FLAGS.matmul_size} x {FLAGS.matmul_size}): **{peak:.1f} GFLOP/s** (the practical limit)\n')
    n = FLAGS.num_seeds
    print(f'| agent | scale | batch | (a) host loop upd/s | (b) fused upd/s | (b)/(a) | (c) {n} vmapped seed-upd/s | '
          f'(c)/({n} x sequential fused) | fused GFLOP/s | % of matmul |')
    print('| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |')
    for r in rows:
        print(f"| {r['agent']} | {r['scale']} | {r['batch']} | {r['host']:.1f} | {r['fused']:.1f} | "
              f"{r['fused'] / r['host']:.2f}x | {r['vmap']:.1f} | {r['vmap'] / r['fused']:.2f}x | {r['gflops']:.1f} | "
              f"{100 * r['gflops'] / peak:.0f}% |")
    seq = bat = float('nan')
    if eval_agent is not None:
        seq, bat = bench_eval(eval_agent)
        print(f'\nEvaluation (pointmaze-medium, untrained HIQL, 1000-step episodes): sequential {seq:.2f} episodes/s, '
              f'{FLAGS.eval_envs} in lockstep {bat:.2f} episodes/s: **{bat / seq:.1f}x**')
    peak_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    stats = device.memory_stats() if hasattr(device, 'memory_stats') else None
    device_peak = f", device peak {stats['peak_bytes_in_use'] / 2**20:.0f} MiB" if stats and 'peak_bytes_in_use' in stats else ''
    print(f'\nPeak memory: host RSS {peak_mb:.0f} MiB{device_peak}.')
    if FLAGS.csv_path:
        write_csv(FLAGS.csv_path, rows, peak, (seq, bat))


if __name__ == '__main__':
    run_absl(main)
