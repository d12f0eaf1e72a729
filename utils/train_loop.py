"""The one training driver every agent plugs into: K updates per dispatch inside one jitted loop.

Each fused step samples its own batch on the device with a JAX sampler (``utils.datasets``) and
calls the agent's pure ``update(batch) -> (agent, info)``. A Python loop over chunks handles
logging, evaluation and checkpoints. ``host_update_steps`` is the readable per-step reference:
numpy sampling on the host and one jitted update per step.
"""

import functools

import jax
import jax.numpy as jnp
import numpy as np


def chunk_boundaries(train_steps, *intervals):
    """Steps after which the host must act (log / eval / save): 1, every interval multiple, the last step."""
    points = {1, train_steps}
    for interval in intervals:
        if interval and interval > 0:
            points.update(range(interval, train_steps + 1, interval))
    return sorted(p for p in points if 1 <= p <= train_steps)


def step_key(key, step):
    """The batch key of global update ``step``: independent of how steps are grouped into dispatches."""
    return jax.random.fold_in(key, step)


@functools.partial(jax.jit, static_argnames=('sampler', 'batch_size'))
def fused_updates(agent, data, key, start_step, num_steps, sampler, batch_size):
    """Updates ``start_step + 1 .. start_step + num_steps`` in one dispatch; returns (agent, last info).

    ``num_steps`` is traced, so one compiled program serves every chunk length (log, eval and save
    boundaries need not line up); the loop lowers to an XLA while loop around the fused
    sample-and-update step.
    """

    def one_step(agent, step):
        batch = sampler.sample(step_key(key, step), data, batch_size)
        return agent.update(batch)

    info_shape = jax.eval_shape(one_step, agent, start_step)[1]
    info0 = jax.tree_util.tree_map(lambda s: jnp.zeros(s.shape, s.dtype), info_shape)

    def body(i, carry):
        return one_step(carry[0], start_step + 1 + i)

    return jax.lax.fori_loop(0, num_steps, body, (agent, info0))


@functools.partial(jax.jit, static_argnames=('sampler', 'batch_size'))
def sample_batch(key, data, sampler, batch_size):
    """One jitted batch (validation batches, example inputs)."""
    return sampler.sample(key, data, batch_size)


def host_update_steps(agent, numpy_sampler, batch_size, rng, num_steps):
    """Reference loop: numpy batch on the host, one jitted update (one dispatch) per step."""
    info = {}
    for _ in range(num_steps):
        batch = numpy_sampler.sample(batch_size, rng)
        agent, info = agent.update(batch)
    return agent, info


def to_host_metrics(info):
    return {k: float(np.asarray(v)) for k, v in info.items()}
