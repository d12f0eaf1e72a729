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
import io
import json
import os
import pickle
from typing import Any

import flax
import flax.linen as nn
import jax
import jax.numpy as jnp
import numpy as np
import optax

from utils.files import atomic_write_bytes, sha256_bytes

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


# --- checkpoints ---------------------------------------------------------------------------------
#
# Parameters are stored with msgpack (``flax.serialization``), which holds arrays and plain values
# only, so opening a file cannot run code, inside one envelope (format, version, meta with the step,
# sha256) for both the per-step ``params_<step>.msgpack`` and the rolling checkpoint. Pickle is read
# only where a user brings OGBench's own ``params_<epoch>.pkl``, and only with ``allow_pickle=True``:
# unpickling a file can execute arbitrary code.


PICKLE_FLAG = '--allow_pickle'
CHECKPOINT_FORMAT = 'agent-checkpoint'
CHECKPOINT_VERSION = 1


class CheckpointError(ValueError):
    """A checkpoint that cannot be used: unreadable, corrupt, truncated, refused or of another agent's shape.

    The message is always one line naming the file.
    """


class CheckpointNotFoundError(CheckpointError, FileNotFoundError):
    """No checkpoint at the given path (also a FileNotFoundError)."""


class PickleRefusedError(CheckpointError):
    """Only a pickle checkpoint is there, and the caller did not opt in with ``allow_pickle=True``."""


def _one_line(error):
    """``TypeName: first line of the message`` of an exception, for one-line error messages."""
    text = str(error).strip().splitlines()
    return f'{type(error).__name__}: {text[0]}' if text else type(error).__name__


def _pickle_refusal(path):
    return PickleRefusedError(f'{path} is a pickle checkpoint, and opening a pickle file can run arbitrary code; '
                              f'pass {PICKLE_FLAG} (allow_pickle=True) only if you trust where it came from.')


def _read_bytes(path):
    try:
        with open(path, 'rb') as f:
            return f.read()
    except FileNotFoundError:
        raise CheckpointNotFoundError(f'No checkpoint at {path}.') from None
    except OSError as e:
        raise CheckpointError(f'{path} is unreadable ({_one_line(e)}).') from None


def _looks_like_pickle(data):
    """Pickle protocols 2-5 start with PROTO (0x80) and the protocol number; msgpack's 0x80 is an empty map."""
    return len(data) > 1 and data[0] == 0x80 and 2 <= data[1] <= 5


def _agent_state(agent):
    return flax.serialization.to_state_dict(jax.device_get(agent))


def _mismatch(target, state, path=''):
    """Where ``state`` (from a file) does not fit ``target`` (the agent's state dict), in words; None if it fits."""
    where = path or '/'
    if isinstance(target, dict):
        if not isinstance(state, dict):
            return f'{where} is a {type(state).__name__} in the file but a dict in the agent'
        extra, missing = sorted(set(state) - set(map(str, target))), sorted(set(map(str, target)) - set(state))
        if extra or missing:
            return f'{where} has keys {extra} only in the file and {missing} only in the agent'
        for key, value in target.items():
            found = _mismatch(value, state[str(key)], f'{path}/{key}')
            if found:
                return found
        return None
    if (target is None) != (state is None) or isinstance(state, dict):
        return f'{where} is {type(state).__name__} in the file but {type(target).__name__} in the agent'
    if target is not None and np.shape(target) != np.shape(state):
        return f'{where} has shape {np.shape(state)} in the file but {np.shape(target)} in the agent'
    return None


def _into_agent(agent, state, path):
    """``from_state_dict`` with one-line errors; arrays are copied so the restored agent owns writable arrays."""
    found = _mismatch(_agent_state(agent), state)
    if found:
        raise CheckpointError(f'{path} does not fit this agent: {found}; check that the agent config matches the '
                              'one the checkpoint was trained with.')
    state = jax.tree_util.tree_map(lambda x: np.array(x) if isinstance(x, np.ndarray) else x, state)
    try:
        return flax.serialization.from_state_dict(agent, state)
    except (KeyError, TypeError, ValueError) as e:
        raise CheckpointError(f'{path} does not fit this agent ({_one_line(e)}).') from None


def _numpy_from_jax_pickle(rebuild, args, array_state, _abstract_state):
    """A pickled ``jax.Array`` as the numpy array it holds. Its abstract-value entries are dropped: older JAX
    releases (OGBench's code asks for jax >= 0.4.26) wrote a ``named_shape`` entry that today's JAX refuses."""
    value = rebuild(*args)
    value.__setstate__(array_state)
    return value


class _ArraysAsNumpy(pickle.Unpickler):
    """OGBench pickles the agent's state dict as it is, so its leaves are ``jax.Array``s: read them as numpy
    arrays (as msgpack gives them), whichever JAX wrote the file."""

    def find_class(self, module, name):
        if (module, name) == ('jax._src.array', '_reconstruct_array'):
            return _numpy_from_jax_pickle
        return super().find_class(module, name)


def _unpickle(path, data):
    try:
        return _ArraysAsNumpy(io.BytesIO(data)).load()
    except Exception as e:  # a broken pickle can raise nearly anything
        raise CheckpointError(f'{path} is unreadable: a corrupt or truncated pickle ({_one_line(e)}).') from None


def save_agent(agent, save_dir, epoch):
    """Save the agent's full state (parameters, optimiser, rng) as ``params_<epoch>.msgpack``; returns the path.

    The file is :func:`save_checkpoint`'s envelope with ``meta = {'step': epoch}``: format, version, step,
    checksum, and the agent's state dict as ``flax.serialization`` msgpack bytes (``agent``), so
    ``flax.serialization.msgpack_restore`` reads it, twice, without this project.
    """
    path = os.path.join(save_dir, f'params_{epoch}.msgpack')
    return save_checkpoint(path, agent, dict(step=int(epoch)))


def restore_agent(agent, restore_path, restore_epoch, allow_pickle=False):
    """Load ``params_<epoch>.msgpack`` from the directory ``restore_path`` into an agent of the same shape.

    The file is :func:`save_agent`'s envelope (its checksum is checked), or a bare msgpack state dict (files
    written before the envelope, such as the committed ``experts/ant``). Without a ``.msgpack`` file, an
    OGBench-style ``params_<epoch>.pkl`` (a pickled ``{'agent': state dict}``) is loaded only with
    ``allow_pickle=True``; otherwise :class:`PickleRefusedError`. No file: :class:`CheckpointNotFoundError`
    (a FileNotFoundError); a corrupt file or one of another agent's shape: :class:`CheckpointError`.
    """
    path = os.path.join(restore_path, f'params_{restore_epoch}.msgpack')
    legacy = os.path.join(restore_path, f'params_{restore_epoch}.pkl')
    if not os.path.exists(path) and os.path.exists(legacy):
        if not allow_pickle:
            raise _pickle_refusal(legacy)
        state = _unpickle(legacy, _read_bytes(legacy))
        if not isinstance(state, dict) or 'agent' not in state:
            raise CheckpointError(f"{legacy} is not an agent checkpoint (no 'agent' entry).")
        return _into_agent(agent, state['agent'], legacy)
    if not os.path.exists(path):
        raise CheckpointNotFoundError(f'No checkpoint at {path} (nor params_{restore_epoch}.pkl); check '
                                      '--restore_path and --restore_epoch.')
    data = _read_bytes(path)
    if _looks_like_pickle(data):
        raise CheckpointError(f'{path} holds a pickle, not msgpack; rename it to params_{restore_epoch}.pkl and '
                              f'pass {PICKLE_FLAG} if you trust it.')
    payload = _msgpack(path, data)
    if isinstance(payload, dict) and 'format' in payload:
        state, _ = _open_envelope(path, payload, CHECKPOINT_FORMAT, 'agent')
    else:
        state = payload
    if not isinstance(state, dict):
        raise CheckpointError(f'{path} is not an agent checkpoint (it holds a {type(state).__name__}).')
    return _into_agent(agent, state, path)


def _msgpack(path, data):
    try:
        return flax.serialization.msgpack_restore(data)
    except Exception as e:  # msgpack raises ValueError, ExtraData, FormatError, StackError, ...
        raise CheckpointError(f'{path} is unreadable: corrupt or truncated ({_one_line(e)}).') from None


def _json_default(value):
    if isinstance(value, np.generic):
        return value.item()
    raise TypeError(f'checkpoint meta must be JSON-able; got a {type(value).__name__}')


def _digest(meta_json, tree_bytes):
    return sha256_bytes(meta_json.encode() + b'\0' + tree_bytes)


def save_checkpoint(path, agent, meta):
    """Write a resumable training checkpoint (agent state + ``meta``) to ``path`` atomically.

    ``meta`` is any JSON-able dict (numpy scalars are accepted and come back as Python numbers; tuples come
    back as lists). It is stored as a JSON string, so arbitrarily large integers, e.g. a numpy PCG64
    ``bit_generator.state``, survive exactly. The file is one msgpack map: ``format``, ``version``,
    ``meta`` (the JSON), ``agent`` (``msgpack_serialize`` of the agent's state dict, as bytes) and
    ``sha256`` (of the meta and agent bytes, so corruption is detected on load).
    """
    return save_state(path, _agent_state(agent), meta, CHECKPOINT_FORMAT, key='agent')


def save_state(path, tree, meta, fmt, key='state'):
    """Any resumable state in the checkpoint envelope, atomically: ``tree`` (nested dicts and lists of arrays and
    numbers, kept with their dtypes) as ``flax.serialization`` msgpack bytes under ``key``, ``meta`` as JSON
    (arbitrarily large integers survive), ``format`` ``fmt``, a version and the sha256 of both. No pickle."""
    meta_json = json.dumps(meta, default=_json_default)
    tree_bytes = flax.serialization.msgpack_serialize(tree)
    payload = {'format': fmt, 'version': CHECKPOINT_VERSION, 'meta': meta_json, key: tree_bytes,
               'sha256': _digest(meta_json, tree_bytes)}
    atomic_write_bytes(path, flax.serialization.msgpack_serialize(payload))
    return path


def load_state(path, fmt, key='state'):
    """``(tree, meta)`` of a file written by :func:`save_state` with format ``fmt``; :class:`CheckpointError`
    (one line) when it is missing, unreadable, a pickle, of another format or corrupt."""
    data = _read_bytes(path)
    if _looks_like_pickle(data):
        raise CheckpointError(f'{path} is a pickle file; this project reads its own checkpoints and saved states as '
                              'msgpack only (a checkpoint.pkl of an older version cannot be resumed).')
    return _open_envelope(path, _msgpack(path, data), fmt, key)


def load_checkpoint(path, agent):
    """``(agent, meta)`` from a file written by :func:`save_checkpoint`; parameters bit-identical, meta equal.

    Every problem (missing, unreadable, corrupt, truncated, a pickle, another agent's shape) raises
    :class:`CheckpointError` with a one-line message. Pickle is read only where a user brings OGBench's own
    files (:func:`restore_agent`), never for this project's checkpoints.
    """
    state, meta = load_state(path, CHECKPOINT_FORMAT, key='agent')
    if not isinstance(state, dict):
        raise CheckpointError(f'{path} is corrupt: its agent entry is not a state dict.')
    return _into_agent(agent, state, path), meta


def _open_envelope(path, payload, fmt, key):
    """(tree, meta) of :func:`save_state`'s envelope, its format, version and checksum checked."""
    if not isinstance(payload, dict) or payload.get('format') != fmt:
        raise CheckpointError(f'{path} is not a {fmt} file written by this project.')
    if payload.get('version') != CHECKPOINT_VERSION:
        raise CheckpointError(f"{path} has checkpoint version {payload.get('version')!r}; this code reads version "
                              f'{CHECKPOINT_VERSION}.')
    meta_json, tree_bytes = payload.get('meta'), payload.get(key)
    if not isinstance(meta_json, str) or not isinstance(tree_bytes, bytes):
        raise CheckpointError(f'{path} is corrupt: its meta or {key} entry is missing.')
    if payload.get('sha256') != _digest(meta_json, tree_bytes):
        raise CheckpointError(f'{path} is corrupt: its checksum does not match its contents.')
    try:
        return flax.serialization.msgpack_restore(tree_bytes), json.loads(meta_json)
    except Exception as e:
        raise CheckpointError(f'{path} is corrupt ({_one_line(e)}).') from None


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
