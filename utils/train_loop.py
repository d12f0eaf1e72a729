"""The one training driver every agent plugs into: K updates per dispatch inside one jitted loop.

Each fused step samples its own batch on the device with the sampler (``utils.datasets``) and
calls the agent's pure ``update(batch) -> (agent, info)``. A Python loop over chunks handles
logging, evaluation and checkpoints. ``host_update_steps`` is the readable per-step reference: the
same sampler and the same batch keys, one dispatch for the batch and one for the update per step.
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


def all_finite(info):
    return jnp.all(jnp.stack([jnp.all(jnp.isfinite(v)) for v in jax.tree_util.tree_leaves(info)]))


def _fused_updates(agent, data, key, start_step, num_steps, sampler, batch_size):
    def one_step(agent, step):
        batch = sampler.sample(batch_size, step_key(key, step), data)
        return agent.update(batch)

    info_shape = jax.eval_shape(one_step, agent, start_step)[1]
    info0 = jax.tree_util.tree_map(lambda s: jnp.zeros(s.shape, s.dtype), info_shape)

    def body(i, carry):
        agent, _, bad = carry
        step = start_step + 1 + i
        agent, info = one_step(agent, step)
        bad = jnp.where((bad == 0) & ~all_finite(info), step, bad)
        return agent, info, bad

    return jax.lax.fori_loop(0, num_steps, body, (agent, info0, jnp.zeros((), jnp.int32)))


@functools.partial(jax.jit, static_argnames=('sampler', 'batch_size'))
def fused_updates(agent, data, key, start_step, num_steps, sampler, batch_size):
    """Updates ``start_step + 1 .. start_step + num_steps`` in one dispatch.

    Returns ``(agent, last info, first_bad_step)``; ``first_bad_step`` is the first update whose
    metrics were NaN or inf (0 if none), so a diverging run is stopped at the right step name.
    ``num_steps`` is traced, so one compiled program serves every chunk length (log, eval and save
    boundaries need not line up); the loop lowers to an XLA while loop around the fused
    sample-and-update step.
    """
    return _fused_updates(agent, data, key, start_step, num_steps, sampler, batch_size)


@functools.partial(jax.jit, static_argnames=('sampler', 'batch_size'))
def fused_updates_seeds(agents, data, keys, start_step, num_steps, sampler, batch_size):
    """:func:`fused_updates` for several seeds at once: agents and keys carry a leading seed axis.

    The dataset is shared (not copied per seed); each seed draws its own batches from its own key.
    """
    run = functools.partial(_fused_updates, sampler=sampler, batch_size=batch_size)
    return jax.vmap(run, in_axes=(0, None, 0, None, None))(agents, data, keys, start_step, num_steps)


@functools.partial(jax.jit, static_argnames=('sampler', 'batch_size'))
def sample_batch(key, data, sampler, batch_size):
    """One jitted batch (validation batches, example inputs)."""
    return sampler.sample(batch_size, key, data)


def host_update_steps(agent, data, key, start_step, num_steps, sampler, batch_size):
    """Reference loop of :func:`fused_updates` (same arguments, same batches): a Python loop of one jitted
    batch and one jitted update per step."""
    info, bad = {}, 0
    for step in range(start_step + 1, start_step + num_steps + 1):
        agent, info = agent.update(sample_batch(step_key(key, step), data, sampler, batch_size))
        if bad == 0 and not bool(all_finite(info)):
            bad = step
    return agent, info, bad


def stack_seeds(seed_agents):
    """One agent whose leaves carry a leading seed axis (static fields such as the optimiser come from the first)."""
    treedef = jax.tree_util.tree_structure(seed_agents[0])
    leaves = [jax.tree_util.tree_leaves(a) for a in seed_agents]
    return jax.tree_util.tree_unflatten(treedef, [np.stack(x) for x in zip(*leaves)])


def seed_slice(tree, i):
    """Seed ``i``'s slice of a tree stacked by :func:`stack_seeds`."""
    return jax.tree_util.tree_map(lambda x: x[i], tree)


def to_host_metrics(info):
    return {k: float(np.asarray(v)) for k, v in info.items()}
