"""OGBench's own expert directories (``data_gen_scripts/main_sac.py``): loaded as this project's experts.

The directories here are written by the tests themselves in OGBench's layout (its ``flags.json`` keys and a
pickled ``{'agent': state dict}`` built leaf by leaf from OGBench's SAC tree), not by this project's writer.
"""

import json
import os
import pickle

import flax
import jax
import jax.numpy as jnp
import numpy as np
import ogbench
import pytest

from data_gen.expert_utils import create_expert, load_expert, sac_config
from data_gen.generate_locomaze import generate
from utils.flax_utils import CheckpointError, PickleRefusedError, restore_agent

OBS_DIM, ACT_DIM = 29, 8  # online-ant-xy-v0: body state without x-y, plus the direction
ACTOR_DIMS, VALUE_DIMS = (16, 16), (12, 12)
STEP = 400000

# OGBench's SAC get_config() as main_sac.py records it (ConfigDict.to_dict(), tuples as JSON lists), with the
# humanoid expert's LayerNorm critic so that the LayerNorm layers are part of the tree.
OGBENCH_AGENT = dict(agent_name='sac', lr=1e-4, batch_size=256, actor_hidden_dims=list(ACTOR_DIMS),
                     value_hidden_dims=list(VALUE_DIMS), layer_norm=True, discount=0.99, tau=0.005,
                     target_entropy=None, target_entropy_multiplier=0.5, tanh_squash=True,
                     state_dependent_std=True, actor_fc_scale=0.01, min_q=True)


def ogbench_flags(**agent_overrides):
    """main_sac.py's flags.json: every absl flag at the top level (absl's own among them), the agent config
    under ``agent``."""
    return dict(run_group='Debug', seed=0, env_name='online-ant-xy-v0', save_dir='exp/OGBench/Debug/sd000_x',
                restore_path=None, restore_epoch=None, seed_steps=10000, train_steps=STEP, train_interval=1,
                num_epochs=1, log_interval=5000, eval_interval=100000, save_interval=STEP, reset_interval=0,
                terminate_at_end=0, eval_episodes=50, eval_temperature=0, eval_gaussian=None, video_episodes=1,
                video_frame_skip=3, eval_on_cpu=1, logtostderr=False, verbosity=-1, help=False,
                agent={**OGBENCH_AGENT, **agent_overrides})


def dense(rng, n_in, n_out, members=None):
    lead = () if members is None else (members,)
    return dict(kernel=rng.normal(0, 0.5, lead + (n_in, n_out)).astype(np.float32),
                bias=rng.normal(0, 0.1, lead + (n_out,)).astype(np.float32))


def mlp(rng, n_in, dims, layer_norm, activate_final, members=None):
    """OGBench's MLP: Dense_i, and LayerNorm_i after each activated layer; ensemble members on axis 0."""
    lead = () if members is None else (members,)
    layers = {}
    for i, size in enumerate(dims):
        layers[f'Dense_{i}'] = dense(rng, n_in, size, members)
        if layer_norm and (i + 1 < len(dims) or activate_final):
            layers[f'LayerNorm_{i}'] = dict(scale=rng.normal(1, 0.1, lead + (size,)).astype(np.float32),
                                            bias=rng.normal(0, 0.1, lead + (size,)).astype(np.float32))
        n_in = size
    return layers


def ogbench_sac_params(rng, value_dims=VALUE_DIMS):
    """The ``params`` of OGBench's SACAgent: a ModuleDict of critic, target critic (2-member ensembles on
    [s; a] ending in one unit), actor (MLP, mean and log-std heads) and alpha (a log-scalar)."""
    critic = lambda: dict(value_net=mlp(rng, OBS_DIM + ACT_DIM, (*value_dims, 1), True, False, members=2))
    return dict(modules_critic=critic(), modules_target_critic=critic(),
                modules_actor=dict(actor_net=mlp(rng, OBS_DIM, ACTOR_DIMS, False, True),
                                   mean_net=dense(rng, ACTOR_DIMS[-1], ACT_DIM),
                                   log_std_net=dense(rng, ACTOR_DIMS[-1], ACT_DIM)),
                modules_alpha=dict(log_value=np.float32(-1.7)))


def ogbench_state(seed=0, value_dims=VALUE_DIMS):
    """``flax.serialization.to_state_dict(agent)`` of OGBench's SACAgent: rng, and the TrainState's step,
    params and optax.adam state (scale_by_adam's count/mu/nu, then the learning-rate scale's empty state)."""
    rng = np.random.default_rng(seed)
    params = ogbench_sac_params(rng, value_dims)
    moments = lambda: jax.tree_util.tree_map(lambda x: rng.normal(0, 1e-3, np.shape(x)).astype(np.float32), params)
    return dict(rng=np.array([0, 42], np.uint32),
                network=dict(step=np.int32(STEP - 9999), params=params,
                             opt_state={'0': dict(count=np.int32(STEP - 10000), mu=moments(), nu=moments()),
                                        '1': {}}))


class OldJaxArray:
    """Pickles as a jax.Array of an older JAX does: its rebuilder also gets a ``named_shape`` entry."""

    def __init__(self, value):
        self.value = np.asarray(value)

    def __reduce__(self):
        from jax._src.array import _reconstruct_array
        return _reconstruct_array, (*self.value.__reduce__(), {'weak_type': False, 'named_shape': {}})


def write_ogbench_dir(path, state, flags=None, leaf=jnp.asarray):
    """An OGBench expert directory: its flags.json and ``params_<STEP>.pkl`` (leaves as ``leaf`` makes them)."""
    os.makedirs(path, exist_ok=True)
    with open(os.path.join(path, 'flags.json'), 'w') as f:
        json.dump(ogbench_flags() if flags is None else flags, f)
    with open(os.path.join(path, f'params_{STEP}.pkl'), 'wb') as f:
        pickle.dump({'agent': jax.tree_util.tree_map(leaf, state)}, f)
    return str(path)


def assert_one_line(error, *parts):
    message = str(error.value)
    assert message and '\n' not in message, message
    for part in parts:
        assert part in message, message


# --- by hand ----------------------------------------------------------------------------------------


def gelu(x):
    return 0.5 * x * (1 + np.tanh(np.sqrt(2 / np.pi) * (x + 0.044715 * x ** 3)))  # flax's default (tanh form)


def layer_norm(x, p):
    return (x - x.mean(-1, keepdims=True)) / np.sqrt(x.var(-1, keepdims=True) + 1e-6) * p['scale'] + p['bias']


def actor_mean(params, obs):
    x = obs.astype(np.float64)
    for i in range(len(ACTOR_DIMS)):
        layer = params['actor_net'][f'Dense_{i}']
        x = gelu(x @ layer['kernel'] + layer['bias'])
    return x @ params['mean_net']['kernel'] + params['mean_net']['bias']


def critic_values(params, obs, actions, member):
    net = {k: jax.tree_util.tree_map(lambda a: a[member], v) for k, v in params['value_net'].items()}
    x = np.concatenate([obs, actions], -1).astype(np.float64)
    for i in range(len(VALUE_DIMS) + 1):
        x = x @ net[f'Dense_{i}']['kernel'] + net[f'Dense_{i}']['bias']
        if i < len(VALUE_DIMS):
            x = layer_norm(gelu(x), net[f'LayerNorm_{i}'])
    return x[:, 0]


# --- tests ------------------------------------------------------------------------------------------


def test_ogbench_tree_is_this_projects_sac_tree():
    """Same keys, shapes and dtypes as this project's SACAgent built from the same config: no renaming needed."""
    agent = create_expert(sac_config({**OGBENCH_AGENT, 'agent_name': 'sac'}), OBS_DIM, ACT_DIM)
    ours = jax.tree_util.tree_leaves_with_path(flax.serialization.to_state_dict(jax.device_get(agent)))
    theirs = jax.tree_util.tree_leaves_with_path(ogbench_state())
    describe = lambda leaves: sorted((jax.tree_util.keystr(p), np.shape(x), np.asarray(x).dtype) for p, x in leaves)
    assert describe(ours) == describe(theirs) and len(ours) == 3 * 29 + 3  # params, mu, nu; rng, step, count


def test_an_ogbench_expert_loads_and_acts_as_its_parameters_say(tmp_path):
    state = ogbench_state()
    agent, flags = load_expert(write_ogbench_dir(tmp_path / 'ant', state), STEP, allow_pickle=True)
    # flags.json in this project's layout: the config, the dims of the task, OGBench's flags one level down.
    assert flags['flags']['env_name'] == 'online-ant-xy-v0' and flags['flags']['seed_steps'] == 10000
    assert flags['dims'] == {'obs_dim': OBS_DIM, 'act_dim': ACT_DIM} and 'agent' not in flags['flags']
    assert agent.config['target_entropy'] == -4.0 and agent.config['layer_norm'] and agent.config['min_q']
    assert (agent.config['log_std_min'], agent.config['log_std_max'], agent.config['backup_entropy']) == (-5, 2, True)
    assert int(agent.network.step) == STEP - 9999
    np.testing.assert_array_equal(agent.rng, state['rng'])

    obs = np.random.default_rng(1).normal(size=(16, OBS_DIM)).astype(np.float32)
    params = state['network']['params']
    # The collection's action, temperature 0: clip(tanh(mean)).
    by_hand = np.clip(np.tanh(actor_mean(params['modules_actor'], obs)), -1, 1)
    np.testing.assert_allclose(agent.sample_actions(obs, seed=jax.random.PRNGKey(0), temperature=0.0), by_hand,
                               atol=1e-5)
    # Both ensemble members (axis 0), LayerNorm after each activation, online and target critic where they belong.
    actions = np.random.default_rng(2).uniform(-1, 1, (16, ACT_DIM)).astype(np.float32)
    for module in ('critic', 'target_critic'):
        qs = agent.network.select(module)(obs, None, actions)
        for member in range(2):
            np.testing.assert_allclose(qs[member], critic_values(params[f'modules_{module}'], obs, actions, member),
                                       rtol=1e-4, atol=1e-4)
    np.testing.assert_allclose(agent.network.select('alpha')(), np.exp(-1.7), rtol=1e-6)
    # Stochastic actions too: equal to this project's agent holding the same state dict.
    same = flax.serialization.from_state_dict(create_expert(agent.config, OBS_DIM, ACT_DIM, seed=5), state)
    for seed in range(3):
        np.testing.assert_array_equal(agent.sample_actions(obs, seed=jax.random.PRNGKey(seed)),
                                      same.sample_actions(obs, seed=jax.random.PRNGKey(seed)))


def test_a_pickle_of_an_older_jax_loads(tmp_path):
    """OGBench's pickles hold jax.Arrays; older JAX pickled a ``named_shape`` entry that current JAX rejects."""
    state = ogbench_state(seed=3)
    path = write_ogbench_dir(tmp_path / 'ant', state, leaf=OldJaxArray)
    with pytest.raises(TypeError, match='named_shape'):  # what a plain unpickling does with such a file today
        pickle.loads(open(os.path.join(path, f'params_{STEP}.pkl'), 'rb').read())
    expected = state['network']['params']['modules_actor']['mean_net']['kernel']
    # restore_agent (main.py --restore_path, and the generator's expert) reads it: the arrays as numpy arrays
    plain = restore_agent(create_expert(sac_config(OGBENCH_AGENT), OBS_DIM, ACT_DIM), path, STEP, allow_pickle=True)
    agent, _ = load_expert(path, STEP, allow_pickle=True)
    for restored in (plain, agent):
        leaf = restored.network.params['modules_actor']['mean_net']['kernel']
        assert isinstance(leaf, np.ndarray)
        np.testing.assert_array_equal(leaf, expected)


def test_without_allow_pickle_it_is_refused(tmp_path):
    path = write_ogbench_dir(tmp_path / 'ant', ogbench_state())
    with pytest.raises(PickleRefusedError) as error:
        load_expert(path, STEP)
    assert_one_line(error, f'params_{STEP}.pkl', 'run arbitrary code', '--allow_pickle')


@pytest.mark.parametrize('flags,message', [
    ({'agent': OGBENCH_AGENT, 'seed': 0}, 'is not an expert flags.json'),  # no env_name anywhere
    ({'env_name': 'online-ant-xy-v0', 'seed': 0}, 'is not an expert flags.json'),  # no agent config
    ([1, 2], 'is not an expert flags.json'),
    (ogbench_flags(agent_name='hiql'), "OGBench 'hiql' run, not a SAC expert"),
    (ogbench_flags(num_qs=10), "Unknown SAC config key 'num_qs'"),
    ({**ogbench_flags(), 'env_name': 'online-cheetah-v0'}, "expert for 'online-cheetah-v0'"),
])
def test_a_broken_flags_json_is_one_line_naming_it(tmp_path, flags, message):
    path = write_ogbench_dir(tmp_path / 'ant', ogbench_state(), flags=flags)
    with pytest.raises(CheckpointError) as error:
        load_expert(path, STEP, allow_pickle=True)
    assert_one_line(error, os.path.join(path, 'flags.json'), message)


def test_unreadable_json_and_mismatched_parameters_are_one_line(tmp_path):
    path = write_ogbench_dir(tmp_path / 'ant', ogbench_state())
    with open(os.path.join(path, 'flags.json'), 'w') as f:
        f.write('{"env_name": "online-ant-xy-v0", ')
    with pytest.raises(CheckpointError) as error:
        load_expert(path, STEP, allow_pickle=True)
    assert_one_line(error, os.path.join(path, 'flags.json'), 'not valid JSON')
    # Parameters of a wider critic than flags.json says.
    path = write_ogbench_dir(tmp_path / 'wide', ogbench_state(value_dims=(20, 12)))
    with pytest.raises(CheckpointError) as error:
        load_expert(path, STEP, allow_pickle=True)
    assert_one_line(error, f'params_{STEP}.pkl', 'does not fit this agent', 'modules_critic/value_net/Dense_0/')


def test_ant_collection_with_an_ogbench_expert(tmp_path):
    restore = write_ogbench_dir(tmp_path / 'ant', ogbench_state())
    path = str(tmp_path / 'antmaze-medium-navigate-v0.npz')
    summary = generate('antmaze-medium-v0', 'navigate', 0.2, 2, 21, seed=0, save_path=path, restore_path=restore,
                       restore_epoch=STEP, progress=False, allow_pickle=True)
    data = ogbench.load_dataset(path)
    assert data['observations'].shape == (40, 29) and data['actions'].shape == (40, 8)
    assert np.all(np.abs(data['actions']) <= 1) and summary['transitions'] == 40
    with pytest.raises(SystemExit, match='--allow_pickle'):
        generate('antmaze-medium-v0', 'navigate', 0.2, 2, 21, seed=0, save_path=str(tmp_path / 'again.npz'),
                 restore_path=restore, restore_epoch=STEP, progress=False)
    with pytest.raises(SystemExit, match='trained on online-ant-xy-v0'):
        generate('humanoidmaze-medium-v0', 'navigate', 0.2, 1, 5, seed=0, save_path=str(tmp_path / 'h.npz'),
                 restore_path=restore, restore_epoch=STEP, progress=False, allow_pickle=True)
