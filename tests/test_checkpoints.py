"""Checkpoint files (utils/flax_utils.py): msgpack parameters and training checkpoints in one envelope with a
checksum; pickle only for OGBench's own files, on request."""

import os
import pickle

import flax
import jax
import numpy as np
import pytest

from agents.sac import get_config
from data_gen.expert_utils import create_expert
from utils.flax_utils import (CHECKPOINT_FORMAT, CHECKPOINT_VERSION, CheckpointError, CheckpointNotFoundError,
                              PickleRefusedError, load_checkpoint, restore_agent, save_agent, save_checkpoint)

TINY = dict(batch_size=4, actor_hidden_dims=(8, 8), value_hidden_dims=(8, 8))


def tiny_agent(seed, hidden=(8, 8)):
    config = get_config()
    config.update({**TINY, 'actor_hidden_dims': hidden})
    return create_expert(config, 5, 2, seed=seed)


@pytest.fixture(scope='module')
def trained():
    """A tiny SAC agent after two updates (so parameters, Adam moments, step and rng all differ from a fresh one)."""
    rng = np.random.default_rng(0)
    agent = tiny_agent(seed=1)
    for _ in range(2):
        agent, _ = agent.update(dict(observations=rng.normal(size=(4, 5)).astype(np.float32),
                                     actions=rng.uniform(-1, 1, (4, 2)).astype(np.float32),
                                     rewards=rng.normal(size=4).astype(np.float32), masks=np.ones(4, np.float32),
                                     next_observations=rng.normal(size=(4, 5)).astype(np.float32)))
    return agent


def assert_same_state(a, b):
    leaves_a = jax.tree_util.tree_leaves_with_path(flax.serialization.to_state_dict(jax.device_get(a)))
    leaves_b = jax.tree_util.tree_leaves_with_path(flax.serialization.to_state_dict(jax.device_get(b)))
    assert [p for p, _ in leaves_a] == [p for p, _ in leaves_b] and len(leaves_a) > 10
    for (_, x), (_, y) in zip(leaves_a, leaves_b):
        assert np.asarray(x).dtype == np.asarray(y).dtype
        np.testing.assert_array_equal(x, y)


def assert_one_line(error):
    message = str(error.value)
    assert message and '\n' not in message, message


def legacy_params(path, agent):
    """An OGBench-style ``params_<epoch>.pkl``: a pickled ``{'agent': state dict}``."""
    with open(path, 'wb') as f:
        pickle.dump({'agent': flax.serialization.to_state_dict(jax.device_get(agent))}, f)


class WritesAFile:
    """A pickle that creates a file when it is opened: what a hostile checkpoint could do."""

    def __init__(self, marker):
        self.marker = marker

    def __reduce__(self):
        return (open, (self.marker, 'w'))


# --- params_<epoch> ----------------------------------------------------------------------------------


def test_save_and_restore_agent_round_trip_is_bit_identical(trained, tmp_path):
    path = save_agent(trained, str(tmp_path), 7)
    assert os.path.basename(path) == 'params_7.msgpack' and os.listdir(tmp_path) == ['params_7.msgpack']
    restored = restore_agent(tiny_agent(seed=5), str(tmp_path), 7)
    assert_same_state(restored, trained)
    # The envelope (format, version, step, checksum) around the agent's state dict, readable with flax alone.
    with open(path, 'rb') as f:
        envelope = flax.serialization.msgpack_restore(f.read())
    assert sorted(envelope) == ['agent', 'format', 'meta', 'sha256', 'version']
    assert (envelope['format'], envelope['version'], envelope['meta']) == (CHECKPOINT_FORMAT, CHECKPOINT_VERSION,
                                                                           '{"step": 7}')
    state = flax.serialization.msgpack_restore(envelope['agent'])
    np.testing.assert_array_equal(state['rng'], np.asarray(trained.rng))
    # The restored agent's arrays are its own (writable), as after a pickle load.
    leaf = restored.network.params['modules_actor']['mean_net']['kernel']
    assert isinstance(leaf, np.ndarray) and leaf.flags.writeable


def test_a_bare_state_dict_file_still_restores(trained, tmp_path):
    """params files written before the envelope (the committed experts/ant among them) hold the bare state dict."""
    state = flax.serialization.to_state_dict(jax.device_get(trained))
    (tmp_path / 'params_6.msgpack').write_bytes(flax.serialization.msgpack_serialize(state))
    assert_same_state(restore_agent(tiny_agent(seed=5), str(tmp_path), 6), trained)


def test_a_flipped_bit_in_the_parameters_is_caught_by_the_checksum(trained, tmp_path):
    data = bytearray(open(save_agent(trained, str(tmp_path), 2), 'rb').read())
    data[len(data) // 2] ^= 0x01  # inside the parameters: msgpack still parses, only the checksum notices
    (tmp_path / 'params_2.msgpack').write_bytes(bytes(data))
    with pytest.raises(CheckpointError, match='checksum') as error:
        restore_agent(tiny_agent(seed=5), str(tmp_path), 2)
    assert_one_line(error)


def test_pickle_params_are_refused_without_the_flag(trained, tmp_path):
    legacy_params(tmp_path / 'params_3.pkl', trained)
    with pytest.raises(PickleRefusedError) as error:
        restore_agent(tiny_agent(seed=5), str(tmp_path), 3)
    assert isinstance(error.value, ValueError) and isinstance(error.value, CheckpointError)
    assert_one_line(error)
    assert 'params_3.pkl' in str(error.value) and 'run arbitrary code' in str(error.value)
    assert '--allow_pickle' in str(error.value)
    # Refused means not opened: a hostile pickle does nothing.
    marker = tmp_path / 'opened'
    with open(tmp_path / 'params_4.pkl', 'wb') as f:
        pickle.dump({'agent': WritesAFile(str(marker))}, f)
    with pytest.raises(PickleRefusedError):
        restore_agent(tiny_agent(seed=5), str(tmp_path), 4)
    assert not marker.exists()


def test_pickle_params_load_with_allow_pickle(trained, tmp_path):
    legacy_params(tmp_path / 'params_3.pkl', trained)
    assert_same_state(restore_agent(tiny_agent(seed=5), str(tmp_path), 3, allow_pickle=True), trained)
    # With both files there, the msgpack one is read (no flag needed).
    save_agent(tiny_agent(seed=9), str(tmp_path), 3)
    assert_same_state(restore_agent(tiny_agent(seed=5), str(tmp_path), 3), tiny_agent(seed=9))


def test_missing_corrupt_and_mismatched_params(trained, tmp_path):
    with pytest.raises(CheckpointNotFoundError) as error:
        restore_agent(tiny_agent(seed=5), str(tmp_path), 1)
    assert isinstance(error.value, FileNotFoundError) and 'params_1.msgpack' in str(error.value)
    assert_one_line(error)
    with open(save_agent(trained, str(tmp_path), 2), 'rb') as f:
        data = f.read()
    for broken in (b'', data[:1], data[:len(data) // 2], data[:-1], data + b'\x00', b'not a checkpoint'):
        (tmp_path / 'params_2.msgpack').write_bytes(broken)
        with pytest.raises(CheckpointError) as error:
            restore_agent(tiny_agent(seed=5), str(tmp_path), 2)
        assert_one_line(error)
    save_agent(trained, str(tmp_path), 2)
    with pytest.raises(CheckpointError, match='does not fit this agent') as error:
        restore_agent(tiny_agent(seed=5, hidden=(8, 6)), str(tmp_path), 2)
    assert_one_line(error)
    legacy_params(tmp_path / 'params_8.pkl', trained)
    (tmp_path / 'params_8.pkl').write_bytes((tmp_path / 'params_8.pkl').read_bytes()[:100])
    with pytest.raises(CheckpointError, match='corrupt or truncated pickle') as error:
        restore_agent(tiny_agent(seed=5), str(tmp_path), 8, allow_pickle=True)
    assert_one_line(error)


# --- rolling training checkpoints ----------------------------------------------------------------------


def host_rng_meta():
    rng = np.random.default_rng(12345)
    rng.random(3)  # a state with large 128-bit integers, part-way through a stream
    return rng, dict(step=40, host_rng=rng.bit_generator.state, train_time=12.345678901234567, note=None,
                     seeds=[0, 1], np_step=np.int64(40))


def test_training_checkpoint_round_trip_is_exact(trained, tmp_path):
    rng, meta = host_rng_meta()
    assert meta['host_rng']['state']['state'] >= 2**64  # msgpack alone could not hold it
    path = str(tmp_path / 'checkpoint.msgpack')
    save_checkpoint(path, trained, meta)
    agent, loaded = load_checkpoint(path, tiny_agent(seed=5))
    assert_same_state(agent, trained)
    assert loaded == meta and isinstance(loaded['np_step'], int)
    again = np.random.default_rng()
    again.bit_generator.state = loaded['host_rng']
    np.testing.assert_array_equal(again.random(5), rng.random(5))
    with pytest.raises(TypeError, match='JSON-able'):
        save_checkpoint(path, trained, dict(rng=rng))
    _, still = load_checkpoint(path, tiny_agent(seed=5))  # a failed save leaves the previous file
    assert still == meta


def test_corrupt_or_truncated_training_checkpoint_raises_one_error(trained, tmp_path):
    path = tmp_path / 'checkpoint.msgpack'
    save_checkpoint(str(path), trained, host_rng_meta()[1])
    data = path.read_bytes()
    flipped = bytearray(data)
    flipped[len(data) // 2] ^= 0x01  # inside the parameters: only the checksum notices
    cases = [b'', data[:1], data[:10], data[:len(data) // 2], data[:-1], data + b'\x00', bytes(flipped),
             b'\x81\xa1a\x01', np.random.default_rng(0).bytes(64)]
    for broken in cases:
        path.write_bytes(broken)
        with pytest.raises(CheckpointError) as error:
            load_checkpoint(str(path), tiny_agent(seed=5))
        assert_one_line(error)
        assert str(path) in str(error.value)
    with pytest.raises(CheckpointNotFoundError):
        load_checkpoint(str(tmp_path / 'nothing.msgpack'), tiny_agent(seed=5))
    save_checkpoint(str(path), trained, {})
    with pytest.raises(CheckpointError, match='does not fit this agent') as error:
        load_checkpoint(str(path), tiny_agent(seed=5, hidden=(8, 6)))
    assert_one_line(error)


def test_a_pickle_rolling_checkpoint_is_refused_and_not_opened(trained, tmp_path):
    """The project's own checkpoints are msgpack only: an older version's pickled checkpoint.pkl is refused, and
    not opened (a hostile pickle does nothing)."""
    marker = tmp_path / 'opened'
    path = tmp_path / 'checkpoint.pkl'
    path.write_bytes(pickle.dumps(dict(agent=WritesAFile(str(marker)), step=40)))
    with pytest.raises(CheckpointError) as error:
        load_checkpoint(str(path), tiny_agent(seed=5))
    assert_one_line(error)
    assert 'pickle' in str(error.value) and str(path) in str(error.value)
    assert not marker.exists()
