"""What an environment step, an action and a SAC update cost here: the numbers an expert's recipe is chosen by.

    taskset -c 0 python bench/expert_costs.py > results/bench_expert_costs_cpu.md   # one core, as budgets count it

For each online expert task (``online-ant-xy-v0``, ``online-humanoid-xy-v0``), in seconds, measured in this
process: an environment step (uniform random actions, resets included), a deterministic action of a
256x2 actor for one observation (jitted, as collection and evaluation call it), and one SAC update at batch
256 for several critics, from this project's default (256x2) to OGBench's humanoid expert (1024x3 with
LayerNorm, mean of the two Qs). From them: env steps per second at one update per env step and at
OGBench's humanoid ``train_interval`` of 4, and what 24 hours of one core buy at each. XLA is asked for one
thread, so that a number is what one core gives when the other runs something else.
"""

import os
import sys
import time

if 'XLA_FLAGS' not in os.environ:  # one core: XLA's CPU client would otherwise use every core it sees
    os.environ['XLA_FLAGS'] = '--xla_cpu_multi_thread_eigen=false intra_op_parallelism_threads=1'
sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

import jax  # noqa: E402
import numpy as np  # noqa: E402

from agents.sac import get_config  # noqa: E402
from data_gen.expert_utils import create_expert  # noqa: E402
from data_gen.online_envs import make_online_env  # noqa: E402

TASKS = ('online-ant-xy-v0', 'online-humanoid-xy-v0')
CRITICS = (  # (label, value_hidden_dims, layer_norm, min_q)
    ('256x2', (256, 256), False, True),
    ('512x2 LayerNorm', (512, 512), True, True),
    ('1024x3 LayerNorm, mean Q (OGBench humanoid)', (1024, 1024, 1024), True, False),
)
DAY = 24 * 3600


def seconds_per(fn, repeats):
    """Mean wall seconds of ``fn()`` over ``repeats`` calls, after one call that compiles or warms up."""
    fn()
    start = time.perf_counter()
    for _ in range(repeats):
        fn()
    return (time.perf_counter() - start) / repeats


def env_step_seconds(task, steps=2000):
    env = make_online_env(task, seed=0)
    rng = np.random.default_rng(0)
    env.reset(seed=0)
    low, high = env.action_space.low, env.action_space.high

    def step():
        _, _, terminated, truncated, _ = env.step(rng.uniform(low, high))
        if terminated or truncated:
            env.reset()
    return seconds_per(step, steps), env.observation_space.shape[0], env.action_space.shape[0]


def random_batch(rng, obs_dim, act_dim, size=256):
    return dict(observations=rng.normal(size=(size, obs_dim)).astype(np.float32),
                actions=rng.uniform(-1, 1, (size, act_dim)).astype(np.float32),
                rewards=rng.normal(size=size).astype(np.float32), masks=np.ones(size, np.float32),
                next_observations=rng.normal(size=(size, obs_dim)).astype(np.float32))


def agent_seconds(obs_dim, act_dim, value_dims, layer_norm, min_q, updates=20):
    """(seconds per action of one observation, seconds per update at batch 256)."""
    config = get_config()
    config.update(value_hidden_dims=value_dims, layer_norm=layer_norm, min_q=min_q)
    agent = create_expert(config, obs_dim, act_dim, seed=0)
    rng = np.random.default_rng(0)
    batch = jax.tree_util.tree_map(jax.numpy.asarray, random_batch(rng, obs_dim, act_dim))
    ob = rng.normal(size=obs_dim).astype(np.float32)
    key = jax.random.PRNGKey(0)
    act = jax.jit(lambda a, o: a.sample_actions(o, seed=key, temperature=0.0))
    action = seconds_per(lambda: np.asarray(act(agent, ob)), 500)
    state = dict(agent=agent)

    def update():
        state['agent'], info = state['agent'].update(batch)
        jax.block_until_ready(info)
    return action, seconds_per(update, updates)


def main():
    print('# Expert training costs on this CPU (one core)\n')
    print(f'Command: `taskset -c 0 python bench/expert_costs.py`; JAX {jax.__version__}, XLA_FLAGS '
          f'`{os.environ["XLA_FLAGS"]}`, {os.cpu_count()} cores visible. Seconds per call (mean after a warm-up '
          'call); an update is one SAC step at batch 256 (actor 256x2).\n')
    print('| task | critic | env step (ms) | action (ms) | update (ms) | env steps/s, 1 update each | '
          '24 h of one core, 1 update each | env steps/s, train_interval 4 | 24 h, train_interval 4 |')
    print('| --- | --- | --- | --- | --- | --- | --- | --- | --- |')
    for task in TASKS:
        step, obs_dim, act_dim = env_step_seconds(task)
        for label, dims, layer_norm, min_q in CRITICS:
            action, update = agent_seconds(obs_dim, act_dim, dims, layer_norm, min_q)
            every, fourth = 1 / (step + action + update), 1 / (step + action + update / 4)
            print(f'| {task} | {label} | {1e3 * step:.3f} | {1e3 * action:.3f} | {1e3 * update:.2f} | '
                  f'{every:.0f} | {every * DAY / 1e6:.2f}M | {fourth:.0f} | {fourth * DAY / 1e6:.2f}M |', flush=True)
    print('\nOGBench\'s humanoid expert: 40M env steps at train_interval 4 (10M updates) with the 1024x3 critic.')


if __name__ == '__main__':
    main()
