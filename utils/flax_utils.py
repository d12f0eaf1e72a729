"""Training-state plumbing shared by every agent: a module dictionary, a train state, checkpoints.

The conventions are OGBench's (so agent files port between the two projects):

* Every agent keeps *all* of its networks in one :class:`ModuleDict`; parameter groups are named
  ``modules_<name>`` and target networks ``modules_target_<name>``.
* :class:`TrainState` holds one optax optimiser over the whole dictionary. A network receives a
  gradient only when it is called with ``params=grad_params``; a call without ``params`` uses the
  stored parameters, i.e. it is a stop-gradient use (targets, critics inside actor losses, ...).
* ``TrainState.step`` counts gradient updates (it starts at 1, like OGBench's), so step-dependent
  behaviour such as DreamHIQL's warm-up reads it instead of needing an extra ``update`` argument.
"""

import functools
import os
import pickle
from typing import Any

import flax
import flax.linen as nn
import jax
import jax.numpy as jnp
import optax

nonpytree_field = functools.partial(flax.struct.field, pytree_node=False)


class ModuleDict(nn.Module):
    """A dictionary of modules, called by name: ``network(x, name='value')``.

    At initialisation (``name=None``) every module is called with its own example inputs, given as
    ``{name: args_tuple}``, so that all parameters get created in one ``init`` call.
    """

    modules: Any

    @nn.compact
    def __call__(self, *args, name=None, **kwargs):
        if name is None:
            if kwargs.keys() != self.modules.keys():
                raise ValueError(f'ModuleDict init needs example inputs for {sorted(self.modules)}.')
            out = {}
            for key, value in kwargs.items():
                out[key] = self.modules[key](*value)
            return out
        return self.modules[name](*args, **kwargs)


class TrainState(flax.struct.PyTreeNode):
    """Parameters, optimiser state and step counter of one agent's ModuleDict."""

    step: int
    apply_fn: Any = nonpytree_field()
    model_def: Any = nonpytree_field()
    params: Any
    tx: Any = nonpytree_field()
    opt_state: Any

    @classmethod
    def create(cls, model_def, params, tx):
        return cls(
            step=jnp.asarray(1, dtype=jnp.int32),
            apply_fn=model_def.apply,
            model_def=model_def,
            params=params,
            tx=tx,
            opt_state=tx.init(params),
        )

    def __call__(self, *args, params=None, method=None, **kwargs):
        """Run the network; with ``params=None`` the stored (gradient-free) parameters are used."""
        if params is None:
            params = self.params
        return self.apply_fn({'params': params}, *args, method=method, **kwargs)

    def select(self, name):
        """``state.select('value')(x, params=p)`` calls the module ``value``."""
        return functools.partial(self, name=name)

    def apply_gradients(self, grads):
        updates, new_opt_state = self.tx.update(grads, self.opt_state, self.params)
        new_params = optax.apply_updates(self.params, updates)
        return self.replace(step=self.step + 1, params=new_params, opt_state=new_opt_state)

    def apply_loss_fn(self, loss_fn):
        """One gradient step on ``loss_fn(params) -> (loss, info)``; adds gradient statistics to info."""
        grads, info = jax.grad(loss_fn, has_aux=True)(self.params)
        leaves = jax.tree_util.tree_leaves(grads)
        info = dict(info)
        info['grad/max'] = jnp.max(jnp.stack([jnp.max(g) for g in leaves]))
        info['grad/min'] = jnp.min(jnp.stack([jnp.min(g) for g in leaves]))
        info['grad/norm'] = optax.global_norm(grads)
        return self.apply_gradients(grads), info


def target_update(network, module_name, tau):
    """Polyak-average ``modules_<name>`` into ``modules_target_<name>``.

    Called with the *pre-step* network, as OGBench does: the target moves towards the online
    parameters from before this step's gradient update (a one-step lag, kept for parity).
    """
    new_target = jax.tree_util.tree_map(
        lambda p, tp: p * tau + tp * (1 - tau),
        network.params[f'modules_{module_name}'],
        network.params[f'modules_target_{module_name}'],
    )
    return {f'modules_target_{module_name}': new_target}


# --- checkpoints (do not change: file format shared with restore and resume) ---------------------


def atomic_write_bytes(path, data):
    """Write ``data`` to ``path`` through a temporary file and a rename, so a kill never leaves half a file."""
    tmp = f'{path}.tmp.{os.getpid()}'
    with open(tmp, 'wb') as f:
        f.write(data)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


def save_agent(agent, save_dir, epoch):
    """Save the agent's full state (parameters, optimiser, rng) as ``params_<epoch>.pkl``."""
    path = os.path.join(save_dir, f'params_{epoch}.pkl')
    state = flax.serialization.to_state_dict(jax.device_get(agent))
    atomic_write_bytes(path, pickle.dumps({'agent': state}))
    return path


def restore_agent(agent, restore_path, restore_epoch):
    """Load ``params_<epoch>.pkl`` from the directory ``restore_path`` into an agent of the same shape."""
    path = os.path.join(restore_path, f'params_{restore_epoch}.pkl')
    if not os.path.exists(path):
        raise FileNotFoundError(f'No checkpoint at {path}; check --restore_path and --restore_epoch.')
    with open(path, 'rb') as f:
        state = pickle.load(f)['agent']
    return flax.serialization.from_state_dict(agent, state)


# --- the update plumbing every agent shares ------------------------------------------------------


def gradient_step(agent, batch, target_modules=()):
    """One Adam step on ``agent.total_loss``, then Polyak updates of ``target_modules``; (new agent, info).

    The agent's rng is split once per step (the loss part is passed to ``total_loss``). Targets
    move towards the *pre-step* online parameters (:func:`target_update`).
    """
    new_rng, rng = jax.random.split(agent.rng)
    new_network, info = agent.network.apply_loss_fn(lambda p: agent.total_loss(batch, p, rng=rng))
    params = dict(new_network.params)
    for name in target_modules:
        params.update(target_update(agent.network, name, agent.config['tau']))
    return agent.replace(network=new_network.replace(params=params), rng=new_rng), info


def sum_losses(parts, batch, grad_params, rng):
    """Sum ``[(name, loss_fn)]`` with ``loss_fn(batch, grad_params, rng) -> (loss, info)``; info as ``name/key``."""
    total, info = 0.0, {}
    for (name, loss_fn), part_rng in zip(parts, jax.random.split(rng, len(parts))):
        loss, part_info = loss_fn(batch, grad_params, part_rng)
        total = total + loss
        info.update({f'{name}/{k}': v for k, v in part_info.items()})
    return total, info


def sample_clipped(network, observations, goals, seed, temperature, module='actor'):
    """Sample ``module``'s policy with its std scaled by ``temperature`` (0: the mean), clipped to [-1, 1]."""
    dist = network.select(module)(observations, goals, temperature=temperature)
    return jnp.clip(dist.sample(seed=seed), -1, 1)
