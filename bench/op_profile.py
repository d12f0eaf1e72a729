"""Where a CPU-preset update spends its time: the profile behind bench.py's fused and vmap ratios.

    python bench/op_profile.py                       # HIQL and DreamHIQL at the CPU preset
    python bench/op_profile.py --agents=hiql --steps=300 --trace_steps=60

Four measurements, all in this process, on the same synthetic PointMaze-shaped data as bench.py:
  1. the per-step host loop taken apart with wall clocks: numpy sampling, the jitted update call
     (host-to-device copy, dispatch, compute), the finiteness check, and the latency of an empty
     jitted call (the dispatch floor);
  2. the fused loop's time per update, and the device sampler alone in the same kind of loop;
  3. an XLA op-level trace (``jax.profiler``, the CPU thunk events) of the fused loop and of the
     8-seed vmapped loop, summed per op class (matmul, gather/slice, other) and per seed-update;
  4. float32 matmul GFLOP/s at the update's own layer shape (batch x 256 x 256), as one matmul and
     as 8 seeds' matmuls batched into one ``dot_general``, next to the large-matmul peak.
The Markdown it prints is ``results/profile_cpu.md``.
"""

import collections
import glob
import gzip
import json
import os
import re
import sys
import tempfile
import time

# The repository root first, in place of this script's folder (whose bench.py would shadow the package).
sys.path[0] = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402
from absl import app, flags  # noqa: E402

from bench.bench import matmul_gflops, seed_stack, synthetic_dataset, timed, training_setup, update_flops  # noqa: E402
from utils.train_loop import all_finite, fused_updates, fused_updates_seeds  # noqa: E402

FLAGS = flags.FLAGS
# --agents, --steps (updates per wall-clock timing) and --num_seeds are bench.py's flags.
flags.DEFINE_integer('trace_steps', 30, 'Updates in each traced window (single seed; the vmapped one uses a third).')

# Thunk events that only wrap other work (the executor, the jit entry, loops); leaves are the rest.
CONTAINERS = ('ThunkExecutor', 'PjitFunction', 'CommonPjRt', 'Handle inputs', 'ParseArguments',
              'PythonRefManager', 'while', 'call', 'conditional', 'TfrtCpu', 'PjRt', 'SlinkyThreadPool', 'H2D', 'D2H')


def op_class(name):
    """Matmul, gather/slice (the sampler's random reads) or other (elementwise, reductions, copies)."""
    low = name.lower()
    if low.startswith('dot') or 'ynn' in low or 'convolution' in low or 'matmul' in low:
        return 'matmul'
    if 'gather' in low or 'slice' in low or 'scatter' in low:
        return 'gather/slice'
    return 'other'


def trace_ops(fn):
    """Run ``fn`` under the profiler: ({op class: summed us over all threads}, op span us, {op name: us}).

    The span runs from the first op's start to the last op's end, so the profiler's own start-up and
    shut-down are not in it; ops on the two cores' threads overlap, so their sum can exceed it.
    """
    options = jax.profiler.ProfileOptions()
    options.python_tracer_level = 0
    log_dir = tempfile.mkdtemp(prefix='dreamhiql_profile_')
    with jax.profiler.trace(log_dir, create_perfetto_trace=True, profiler_options=options):
        jax.block_until_ready(fn())
    path = glob.glob(os.path.join(log_dir, '**', 'perfetto_trace.json.gz'), recursive=True)[0]
    with gzip.open(path) as f:
        trace = json.load(f)
    events = trace['traceEvents'] if isinstance(trace, dict) else trace
    per_class, per_op = collections.Counter(), collections.Counter()
    start, end = float('inf'), float('-inf')
    for e in events:
        if e.get('ph') != 'X' or e['name'].startswith('$') or e['name'].startswith(CONTAINERS):
            continue
        per_class[op_class(e['name'])] += e.get('dur', 0.0)
        per_op[e['name']] += e.get('dur', 0.0)
        start, end = min(start, e['ts']), max(end, e['ts'] + e.get('dur', 0.0))
    return per_class, end - start, per_op


def hlo_op_labels(hlo_text):
    """{op name: 'shape, fwd|bwd, module path'} for the thunks of a compiled program's HLO text.

    A fusion is labelled by the first dot (else the first op) in its fused computation, so the
    profile's opaque ``ynn_fusion.73`` reads e.g. ``f32[8,2,256,256] fwd modules_value/.../Dense_1``.
    """
    comps, cur = {}, None
    for line in hlo_text.splitlines():
        head = re.match(r'^(?:ENTRY )?(%[\w.\-]+) .*\{$', line)
        if head:
            cur = comps.setdefault(head.group(1), [])
        elif line.startswith('}'):
            cur = None
        elif cur is not None:
            cur.append(line)
    labels = {}
    for lines in comps.values():
        for line in lines:
            m = re.match(r'\s*(?:ROOT )?%([\w.\-]+) = (\S+?)(?:\{[^}]*\})? ', line)
            if not m:
                continue
            calls = re.search(r'calls=(%[\w.\-]+)', line)
            body = comps.get(calls.group(1), []) if calls else []
            inner = [b for b in body if ' dot(' in b] or body or [line]
            meta = re.search(r'op_name="([^"]+)"', inner[0]) or re.search(r'op_name="([^"]+)"', line)
            path = meta.group(1) if meta else ''
            direction = 'bwd' if 'transpose(' in path else 'fwd'
            module = path.split('ModuleDict/')[-1] if 'ModuleDict/' in path else path.split('/')[-1]
            labels[m.group(1)] = f'{m.group(2)} {direction} {module}'
    return labels


def mean_time(fn, reps):
    jax.block_until_ready(fn())
    t0 = time.perf_counter()
    for _ in range(reps):
        jax.block_until_ready(fn())
    return (time.perf_counter() - t0) / reps


def layer_matmul_gflops(batch, width=256, seeds=1, reps=200):
    """GFLOP/s of (batch x width) @ (width x width), one at a time or ``seeds`` of them batched."""
    x = jnp.ones((seeds, batch, width), jnp.float32)
    w = jnp.ones((seeds, width, width), jnp.float32) * 0.01
    f = jax.jit(lambda x, w: jnp.einsum('sbi,sij->sbj', x, w)) if seeds > 1 else jax.jit(lambda x, w: x[0] @ w[0])
    t = mean_time(lambda: f(x, w), reps)
    return 2 * seeds * batch * width * width / t / 1e9


@jax.jit
def _noop(x):
    return x


def host_loop_parts(agent, host, bs, steps):
    """Wall-clock parts of one reference host-loop step (seconds each)."""
    rng = np.random.default_rng(0)
    batches = [host.sample(bs, rng) for _ in range(steps)]
    t0 = time.perf_counter()
    for _ in range(steps):
        host.sample(bs, rng)
    t_sample = (time.perf_counter() - t0) / steps
    agent.update(batches[0])  # compile
    t_update, t_check = 0.0, 0.0
    for b in batches:
        t1 = time.perf_counter()
        agent, info = agent.update(b)
        jax.block_until_ready(info)
        t2 = time.perf_counter()
        bool(all_finite(info))
        t_check += time.perf_counter() - t2
        t_update += t2 - t1
    x = jnp.zeros(())
    t_dispatch = mean_time(lambda: _noop(x), 1000)
    return dict(sample=t_sample, update=t_update / steps, check=t_check / steps, dispatch=t_dispatch)


def fused_parts(agent, data, sampler, bs, steps):
    key = jax.random.PRNGKey(0)
    fused_updates(agent, data, key, 0, 1, sampler, bs)  # compile
    _, t = timed(lambda: fused_updates(agent, data, key, 0, steps, sampler, bs)[0])

    @jax.jit
    def sample_only(key):
        def body(i, acc):
            batch = sampler.sample(bs, jax.random.fold_in(key, i), data)
            return acc + sum(jnp.sum(v).astype(jnp.float32) for v in jax.tree_util.tree_leaves(batch))
        return jax.lax.fori_loop(0, steps, body, jnp.zeros((), jnp.float32))

    sample_only(key)
    _, t_s = timed(lambda: sample_only(key))
    return dict(step=t / steps, sample=t_s / steps)


def profile_agent(name, high, low):
    config, sampler, host, data, agent = training_setup(name, 'cpu', high, low)
    bs, steps = config.batch_size, FLAGS.steps
    hp = host_loop_parts(agent, host, bs, steps)
    fp = fused_parts(agent, data, sampler, bs, steps)
    flops = update_flops(agent, jax.tree_util.tree_map(jnp.asarray, host.sample(bs, np.random.default_rng(1))))

    key = jax.random.PRNGKey(0)
    n1 = FLAGS.trace_steps
    labels1 = hlo_op_labels(fused_updates.lower(agent, data, key, 0, n1, sampler, bs).compile().as_text())
    single, wall1, ops1 = trace_ops(lambda: fused_updates(agent, data, key, 0, n1, sampler, bs)[0])
    stacked, keys = seed_stack(name, high, config, FLAGS.num_seeds)
    nv = max(2, n1 // 3)
    fused_updates_seeds(stacked, data, keys, 0, 1, sampler, bs)  # compile
    labelsv = hlo_op_labels(fused_updates_seeds.lower(stacked, data, keys, 0, nv, sampler, bs).compile().as_text())
    vm, wallv, opsv = trace_ops(lambda: fused_updates_seeds(stacked, data, keys, 0, nv, sampler, bs)[0])
    per_update = {k: v / n1 for k, v in single.items()}
    per_seed_update = {k: v / (nv * FLAGS.num_seeds) for k, v in vm.items()}
    return dict(name=name, host=hp, fused=fp, flops=flops, single=per_update, wall1=wall1 / n1,
                vmap=per_seed_update, wallv=wallv / (nv * FLAGS.num_seeds), ops1=ops1, opsv=opsv,
                n1=n1, nv=nv * FLAGS.num_seeds, labels1=labels1, labelsv=labelsv)


def ms(seconds):
    return f'{1e3 * seconds:.2f}'


def print_report(rows, peak, mm1, mm8):
    print(f'\nfloat32 matmul: 2048 x 2048 **{peak:.0f} GFLOP/s**; the update\'s layer shape (256 x 256 @ 256 x 256): '
          f'**{mm1:.0f} GFLOP/s** one at a time, **{mm8:.0f} GFLOP/s** as {FLAGS.num_seeds} seeds batched in one dot_general.\n')
    print('## 1-2. Host loop taken apart, and the fused loop (ms per update)\n')
    print('| agent | numpy sample | update call (copy + dispatch + compute) | finiteness check | empty jitted call '
          '| host step (sum) | fused step | device sampler alone | best possible fused/host | '
          'update GFLOP/s (fused) |')
    print('| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |')
    for r in rows:
        h, f = r['host'], r['fused']
        host_step = h['sample'] + h['update'] + h['check']
        # If fusion removed every host cost and the sampler were free, a step would still cost the
        # update's compute, which is at least the fused step minus the device sampler.
        bound = host_step / max(f['step'] - f['sample'], 1e-9)
        print(f"| {r['name']} | {ms(h['sample'])} | {ms(h['update'])} | {ms(h['check'])} | {ms(h['dispatch'])} | "
              f"{ms(host_step)} | {ms(f['step'])} | {ms(f['sample'])} | {bound:.2f}x | {r['flops'] / f['step'] / 1e9:.0f} |")
    print('\n## 3. XLA op-level trace, ms of op time per update (single seed) and per seed-update '
          f'({FLAGS.num_seeds} vmapped seeds)\n')
    print('| agent | run | matmul | gather/slice | other ops | sum of ops (all threads) | op span (wall) | '
          'cores busy | update flops / matmul time, GFLOP/s |')
    print('| --- | --- | --- | --- | --- | --- | --- | --- | --- |')
    for r in rows:
        for label, d, wall in (('1 seed', r['single'], r['wall1']), (f"{FLAGS.num_seeds} seeds (per seed)", r['vmap'], r['wallv'])):
            total = sum(d.values())
            print(f"| {r['name']} | {label} | {d.get('matmul', 0) / 1e3:.2f} | {d.get('gather/slice', 0) / 1e3:.2f} | "
                  f"{d.get('other', 0) / 1e3:.2f} | {total / 1e3:.2f} | {wall / 1e3:.2f} | {total / wall:.2f} | "
                  f"{r['flops'] / max(d.get('matmul', 0), 1e-9) / 1e3:.0f} |")
    for r in rows:
        print(f"\nTop ops, {r['name']}, 1 seed (ms per update) | {FLAGS.num_seeds} seeds (ms per seed-update):\n")
        print('| op (1 seed) | what | ms | op (vmapped) | what | ms |')
        print('| --- | --- | --- | --- | --- | --- |')
        top1 = r['ops1'].most_common(8)
        topv = r['opsv'].most_common(8)
        for (a, ta), (b, tb) in zip(top1, topv):
            print(f"| {a} | {r['labels1'].get(a, '?')} | {ta / r['n1'] / 1e3:.2f} | "
                  f"{b} | {r['labelsv'].get(b, '?')} | {tb / r['nv'] / 1e3:.2f} |")


def main(_):
    device = jax.devices()[0]
    load = os.getloadavg()[0] if hasattr(os, 'getloadavg') else float('nan')
    print(f'# Profile on {device.platform}, {os.cpu_count()} CPU cores, jax {jax.__version__}, load average {load:.2f}')
    high, low = synthetic_dataset(), synthetic_dataset(seed=1)
    peak = matmul_gflops()
    mm1 = layer_matmul_gflops(256)
    mm8 = layer_matmul_gflops(256, seeds=FLAGS.num_seeds)
    rows = []
    for name in FLAGS.agents:
        rows.append(profile_agent(name, high, low))
        print(f'profiled {name}', file=sys.stderr, flush=True)
    print_report(rows, peak, mm1, mm8)


if __name__ == '__main__':
    app.run(main)
