"""Locomotion experts: SAC (shapes, hand checks), online envs, expert training and resume, ant collection, report."""

import json
import os
import pickle
import subprocess
import sys
import types

import flax
import jax
import jax.numpy as jnp
import numpy as np
import ogbench
import pytest

from agents.sac import _network_and_optimizer, get_config, resolve_target_entropy
from data_gen.expert_training import RESUME_FILE, RESUME_FORMAT, ExpertTrainingError, train
from data_gen import expert_utils
from data_gen.expert_utils import ReplayBuffer, create_expert, evaluate_expert, expert_input, load_expert
from data_gen.generate_locomaze import generate, make_body_policy
from data_gen.online_envs import make_online_env, repeat_step
from data_gen.paper_datasets import missing_commands, paper_datasets, render_commands_sh
from data_gen.report import report
from envs.env_utils import EXPERTS, env_name_from_dataset, make_env, parse_dataset_type
from envs.maze_utils import MazeOracle, ScopedNumpyRNG, bfs_distances, free_cells
from utils.flax_utils import load_state
from utils.log_utils import read_csv
from utils.networks import DiagGaussian

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
ANT_EXPERT, ANT_STEP = os.path.join(ROOT, EXPERTS['antmaze'][0]), EXPERTS['antmaze'][1]
TINY = dict(batch_size=8, actor_hidden_dims=(16, 16), value_hidden_dims=(16, 16))


# The SimBa switches on, at a tiny width: one residual block in the critic and the actor, inputs normalised.
TINY_SIMBA = dict(obs_norm=True, critic_blocks=1, actor_blocks=1, value_hidden_dims=(16,), actor_hidden_dims=(16,))


def tiny_config(**overrides):
    config = get_config()
    config.update({**TINY, **overrides})
    return config


def random_batch(rng, n, obs_dim, act_dim):
    return dict(observations=rng.normal(size=(n, obs_dim)).astype(np.float32),
                actions=rng.uniform(-1, 1, (n, act_dim)).astype(np.float32),
                rewards=rng.normal(size=n).astype(np.float32), masks=np.ones(n, np.float32),
                next_observations=rng.normal(size=(n, obs_dim)).astype(np.float32))


# --- SAC ---------------------------------------------------------------------------------------------


def test_sac_shapes_and_finite_losses():
    rng = np.random.default_rng(0)
    agent = create_expert(tiny_config(), 29, 8, seed=0)
    for _ in range(3):
        agent, info = agent.update(random_batch(rng, 8, 29, 8))
    assert all(np.isfinite(float(v)) for v in info.values())
    assert {'critic/critic_loss', 'actor/actor_loss', 'alpha/alpha_loss', 'alpha/alpha', 'actor/entropy'} <= set(info)
    obs = rng.normal(size=(5, 29)).astype(np.float32)
    actions = agent.sample_actions(obs, seed=jax.random.PRNGKey(1))
    assert actions.shape == (5, 8) and np.all(np.abs(actions) <= 1)
    assert agent.sample_actions(obs[0], seed=jax.random.PRNGKey(1)).shape == (8,)
    # Temperature 0: tanh of the mean, whatever the seed.
    a0 = agent.sample_actions(obs, seed=jax.random.PRNGKey(1), temperature=0.0)
    a1 = agent.sample_actions(obs, seed=jax.random.PRNGKey(2), temperature=0.0)
    mean = agent.network.select('actor')(obs).loc
    np.testing.assert_allclose(a0, a1)
    np.testing.assert_allclose(a0, np.tanh(mean), atol=1e-6)


def test_init_temperature_sets_the_first_alpha():
    for value in (1.0, 0.01):
        alpha = create_expert(tiny_config(init_temperature=value), 29, 8).network.select('alpha')()
        assert float(alpha) == pytest.approx(value, rel=1e-6)


def test_target_entropy_and_layer_norm_only_in_critic():
    assert create_expert(tiny_config(), 29, 8).config['target_entropy'] == -4.0
    assert resolve_target_entropy(tiny_config(), 21) == -10.5  # humanoid
    assert resolve_target_entropy(tiny_config(target_entropy=-1.0), 8) == -1.0
    config = dict(tiny_config(layer_norm=True), target_entropy=-4.0)
    network_def, _ = _network_and_optimizer(tuple(sorted(config.items())), 8)
    ex_sa = (jnp.zeros((1, 29)), None, jnp.zeros((1, 8)))
    shapes = jax.eval_shape(lambda k: network_def.init(k, critic=ex_sa, target_critic=ex_sa,
                                                       actor=(jnp.zeros((1, 29)),), alpha=()), jax.random.PRNGKey(0))

    def flat(tree):
        return ' '.join(jax.tree_util.keystr(k) for k, _ in jax.tree_util.tree_leaves_with_path(tree))

    assert 'LayerNorm' in flat(shapes['params']['modules_critic'])
    assert 'LayerNorm' not in flat(shapes['params']['modules_actor'])
    agent = create_expert(tiny_config(), 29, 8)
    assert float(agent.network.select('alpha')()) == 1.0  # log alpha starts at 0


def test_simba_switches_build_residual_networks_and_freeze_observation_statistics():
    """critic_blocks / actor_blocks give SimBa's residual networks; obs_norm's statistics never move with updates."""
    default = create_expert(tiny_config(), 29, 8)
    assert 'modules_obs_norm' not in default.network.params  # OGBench's parameter tree when the switches are off
    agent = create_expert(tiny_config(critic_blocks=2, actor_blocks=1, obs_norm=True, value_hidden_dims=(16,),
                                      actor_hidden_dims=(12,)), 29, 8)
    critic = agent.network.params['modules_critic']['value_net']
    assert critic['Dense_0']['kernel'].shape == (2, 29 + 8, 16)  # embedding, both ensemble members
    assert critic['Dense_1']['kernel'].shape == (2, 16, 64) and critic['Dense_4']['kernel'].shape == (2, 64, 16)
    assert critic['Dense_5']['kernel'].shape == (2, 16, 1)  # two blocks, then the output layer
    assert sorted(k for k in critic if k.startswith('LayerNorm')) == ['LayerNorm_0', 'LayerNorm_1', 'LayerNorm_2']
    assert agent.network.params['modules_actor']['actor_net']['Dense_1']['kernel'].shape == (12, 48)
    rng = np.random.default_rng(0)
    buffer_obs = rng.normal(3.0, 5.0, size=(500, 29)).astype(np.float32)
    agent = agent.with_obs_stats(buffer_obs)
    stats = jax.device_get(agent.network.params['modules_obs_norm'])
    np.testing.assert_allclose(stats['mean'], buffer_obs.mean(0), rtol=1e-5)
    for _ in range(3):
        agent, info = agent.update(random_batch(rng, 8, 29, 8))
    assert all(np.isfinite(float(v)) for v in info.values())
    after = jax.device_get(agent.network.params['modules_obs_norm'])
    for key in ('mean', 'std'):
        np.testing.assert_array_equal(after[key], stats[key])
    obs = buffer_obs[:4]
    normalised = np.clip((obs - stats['mean']) / stats['std'], -10, 10)
    np.testing.assert_allclose(agent.sample_actions(obs, seed=jax.random.PRNGKey(0), temperature=0.0),
                               np.tanh(agent.network.select('actor')(normalised).loc), atol=1e-6)


def test_tanh_log_prob_by_hand():
    loc, scale = jnp.array([0.5, -0.3]), jnp.array([2.0, 0.5])
    key = jax.random.PRNGKey(3)
    action, log_prob = DiagGaussian(loc, scale, tanh_squash=True).sample_and_log_prob(key)
    eps = np.asarray(jax.random.normal(key, (2,)))
    u = np.array([0.5, -0.3]) + np.array([2.0, 0.5]) * eps  # pre-tanh sample: loc + scale * eps
    gauss = np.sum(-0.5 * eps**2 - np.log([2.0, 0.5]) - 0.5 * np.log(2 * np.pi))
    expected = gauss - np.sum(np.log(1 - np.tanh(u) ** 2))
    np.testing.assert_allclose(action, np.tanh(u), rtol=1e-5)
    np.testing.assert_allclose(log_prob, expected, rtol=1e-4)


def test_critic_loss_is_a_mean_over_members_with_min_and_entropy_backup():
    rng = np.random.default_rng(1)
    agent = create_expert(tiny_config(), 29, 8, seed=0)
    agent, _ = agent.update(random_batch(rng, 8, 29, 8))  # online and target critics now differ
    batch = random_batch(rng, 8, 29, 8)
    batch['masks'][:3] = 0.0
    key = jax.random.PRNGKey(7)
    _, info = agent.total_loss(batch, None, rng=key)

    @jax.jit
    def by_hand(agent, batch):
        critic_key = jax.random.split(key)[0]  # total_loss gives the critic the first half of its key
        actor = agent.network.select('actor')(batch['next_observations'])
        next_a, next_lp = actor.sample_and_log_prob(seed=critic_key)
        tq = agent.network.select('target_critic')(batch['next_observations'], None, next_a)
        alpha = agent.network.select('alpha')()
        y = batch['rewards'] + 0.99 * batch['masks'] * (tq.min(axis=0) - alpha * next_lp)
        q = agent.network.select('critic')(batch['observations'], None, batch['actions'])
        return [jnp.mean((q[k] - y) ** 2) for k in range(2)]

    per_member = by_hand(agent, batch)
    np.testing.assert_allclose(info['critic/critic_loss'], np.mean(per_member), rtol=1e-4)
    # L_alpha = alpha * (H - H_target) with H = -mean log pi and H_target = -0.5 * 8 = -4.
    np.testing.assert_allclose(info['alpha/alpha_loss'], info['alpha/alpha'] * (info['actor/entropy'] + 4.0), rtol=1e-5)


def test_polyak_update_uses_the_pre_step_online_critic():
    rng = np.random.default_rng(2)
    agent1, _ = create_expert(tiny_config(), 29, 8, seed=0).update(random_batch(rng, 8, 29, 8))
    agent2, _ = agent1.update(random_batch(rng, 8, 29, 8))
    online1, target1 = agent1.network.params['modules_critic'], agent1.network.params['modules_target_critic']
    expected = jax.tree_util.tree_map(lambda o, t: 0.005 * o + 0.995 * t, online1, target1)
    for e, got in zip(jax.tree_util.tree_leaves(expected),
                      jax.tree_util.tree_leaves(agent2.network.params['modules_target_critic'])):
        np.testing.assert_allclose(got, e, rtol=1e-6, atol=1e-7)


def test_replay_buffer_ring_and_state_round_trip():
    buf = ReplayBuffer(3, 2, 1)
    for i in range(5):
        buf.add([i, i], [i], i, 1.0, [i + 1, i + 1])
    assert buf.size == 3 and buf.pointer == 2
    np.testing.assert_array_equal(buf.data['rewards'], [3, 4, 2])
    again = ReplayBuffer.from_state_dict(pickle.loads(pickle.dumps(buf.state_dict())))
    a, b = buf.sample(np.random.default_rng(0), 16), again.sample(np.random.default_rng(0), 16)
    for k in a:
        np.testing.assert_array_equal(a[k], b[k])


# --- online envs -----------------------------------------------------------------------------------


def test_online_ant_direction_reward_and_seeding():
    runs = []
    for _ in range(2):
        env = make_online_env('online-ant-xy-v0', seed=5)
        ob, _ = env.reset()
        assert ob.shape == (29,) and np.isclose(np.linalg.norm(ob[-2:]), 1.0)
        rng = np.random.default_rng(0)
        zs, rewards = [], []
        for t in range(101):
            xy = env.unwrapped.data.qpos[:2].copy()
            z = env.z.copy()
            ob, reward, terminated, truncated, info = env.step(rng.uniform(-1, 1, 8) * 0.3)
            np.testing.assert_allclose(reward, (env.unwrapped.data.qpos[:2] - xy) @ z)
            zs.append(ob[-2:])
            rewards.append(reward)
        runs.append((np.array(zs), np.array(rewards)))
        assert np.allclose(zs[98], zs[0]) and not np.allclose(zs[99], zs[0])  # redrawn after step 100
    for a, b in zip(*runs):
        np.testing.assert_array_equal(a, b)


def test_humanoid_fall_height_ends_a_training_episode_only_when_the_head_is_low():
    """Random actions topple the humanoid: with fall_height=1 the episode ends at the first step whose head is
    below 1 m (never before); the same seed without it runs on, as OGBench's never-terminating episodes."""
    from data_gen.online_envs import head_height
    heights = {}
    for fall in (0.0, 1.0):
        env = make_online_env('online-humanoid-xy-v0', seed=0, fall_height=fall)
        rng = np.random.default_rng(0)
        heights[fall] = []
        for _ in range(60):
            *_, terminated, _, _ = env.step(rng.uniform(-1, 1, 21))
            heights[fall].append((head_height(env), terminated))
            if terminated:
                break
    assert not any(t for _, t in heights[0.0]) and len(heights[0.0]) == 60
    *before, (last_height, last_terminated) = heights[1.0]
    assert last_terminated and last_height < 1.0 and all(h >= 1.0 for h, _ in before)
    assert [h for h, _ in heights[1.0]] == [h for h, _ in heights[0.0][:len(heights[1.0])]]  # same physics
    with pytest.raises(ValueError, match='humanoid option'):
        make_online_env('online-ant-xy-v0', fall_height=1.0)


class ScriptedHeadEnv:
    """An env whose head height follows a script, one value a step; the episode ends after the last."""

    def __init__(self, heights):
        self.heights, self.t, self.unwrapped = heights, 0, types.SimpleNamespace(dt=0.025)

    def reset(self):
        self.t = 0
        return np.zeros(3, np.float32), {}

    def step(self, action):
        self.h, self.t = self.heights[self.t], self.t + 1
        return np.zeros(3, np.float32), 0.0, False, self.t == len(self.heights), dict(displacement=0.0)


def test_humanoid_evaluation_counts_a_fall_after_getting_up_apart_from_the_reset_fall(monkeypatch):
    """fell: below 1 m at some step; fell_after_up: below again after being back above; standing_share."""
    monkeypatch.setattr(expert_utils, 'head_height', lambda env: env.h)
    scripts = [[1.5, 0.5, 0.5, 1.2, 1.3, 0.8],  # the reset's fall, up, down again
               [1.5, 1.4, 1.4],  # lands on its feet
               [1.5, 0.5, 0.5, 1.2]]  # the reset's fall, then up for good
    agent = types.SimpleNamespace(sample_actions=lambda obs, seed, temperature: np.zeros((len(obs), 21)))
    metrics = evaluate_expert(agent, 'online-humanoid-xy-v0', 3, seed=0, envs=[ScriptedHeadEnv(s) for s in scripts])
    assert metrics['evaluation/fell'] == pytest.approx(2 / 3)
    assert metrics['evaluation/fell_after_up'] == pytest.approx(1 / 3)
    assert metrics['evaluation/standing_share'] == pytest.approx((3 / 6 + 1 + 2 / 4) / 3)
    assert metrics['evaluation/episode_length'] == pytest.approx(13 / 3)


def test_evaluation_with_action_repeat_queries_the_policy_every_other_step(monkeypatch):
    monkeypatch.setattr(expert_utils, 'head_height', lambda env: env.h)
    queries = []

    def sample_actions(obs, seed, temperature):
        queries.append(len(obs))
        return np.zeros((len(obs), 21))

    agent = types.SimpleNamespace(sample_actions=sample_actions)
    envs = [ScriptedHeadEnv([1.5] * 5), ScriptedHeadEnv([1.5] * 3)]
    metrics = evaluate_expert(agent, 'online-humanoid-xy-v0', 2, seed=0, envs=envs, action_repeat=2)
    assert len(queries) == 3 and metrics['evaluation/episode_length'] == 4  # env steps 0, 2 and 4


@pytest.mark.parametrize('maze_name,online_name', [('antmaze-medium-v0', 'online-ant-xy-v0'),
                                                    ('humanoidmaze-medium-v0', 'online-humanoid-xy-v0')])
def test_online_observation_is_maze_observation_without_xy(maze_name, online_name):
    """The expert's training input (online obs without z) equals the maze obs without x-y for one body state."""
    online = make_online_env(online_name, seed=0)
    online.reset()
    rng = np.random.default_rng(0)
    act_dim = online.action_space.shape[0]
    for _ in range(5):
        ob, *_ = online.step(rng.uniform(-1, 1, act_dim))
    maze = make_env(maze_name)
    maze.reset(seed=0)
    u_on, u_mz = online.unwrapped, maze.unwrapped
    qpos = u_on.data.qpos.copy()
    qpos[:2] += np.array([0.3, -0.2]) - qpos[:2]  # the middle of cell (1, 1), far from walls
    u_mz.set_state(qpos, u_on.data.qvel.copy())
    maze_ob = u_mz.get_ob()
    assert maze_ob.shape == (ob.shape[0],)  # 29 / 69: (obs without x-y) + 2 direction entries
    np.testing.assert_allclose(maze_ob[2:], ob[:-2], atol=1e-9)
    np.testing.assert_allclose(expert_input(maze_ob, ob[-2:]), ob, atol=1e-9)
    for _ in range(3):  # and the bodies move alike
        action = rng.uniform(-1, 1, act_dim)
        ob, *_ = online.step(action)
        maze_ob, *_ = maze.step(action)
        np.testing.assert_allclose(maze_ob[2:], ob[:-2], atol=1e-4)


# --- training, resume, checkpoints, collection ---------------------------------------------------


def run_args(save_dir, **overrides):
    args = dict(env_name='online-ant-xy-v0', save_dir=str(save_dir), seed=3, train_steps=100, max_episode_steps=30,
                train_interval=1, start_training=40, buffer_size=1000, log_interval=25, eval_interval=1000,
                eval_episodes=2,
                save_interval=50, checkpoint_interval=50, resume=False, overwrite=False, progress=False,
                fall_height=0.0, action_repeat=1)
    args.update(overrides)
    return types.SimpleNamespace(**args)


def without_time(rows):
    return [{k: v for k, v in r.items() if not k.startswith('time/')} for r in rows]


@pytest.fixture(scope='module')
def expert_runs(tmp_path_factory):
    """A: 100 steps in one go. B: 50 steps, then ``--resume`` to 100 (in-process: the CLI calls the same ``train``)."""
    root = tmp_path_factory.mktemp('experts')
    run_a = train(run_args(root / 'a'), tiny_config())
    train(run_args(root / 'b', train_steps=50), tiny_config())
    train(run_args(root / 'b', resume=True), tiny_config())
    return root, run_a


class StopAtStep:
    """A stop request that arrives while env step ``step`` runs (the loop reads ``signum`` once a step)."""

    def __init__(self, step):
        self.reads, self.step = 0, step

    @property
    def signum(self):
        self.reads += 1
        return 15 if self.reads >= self.step else None


def test_a_stop_request_checkpoints_the_current_step_and_resumes_bit_for_bit(expert_runs, tmp_path):
    """Stopped at step 63 (between the 50-step checkpoints), resumed to 100: the same as run A in one go."""
    stopped = train(run_args(tmp_path), tiny_config(), stop=StopAtStep(63))
    assert stopped.step == 63 and not (tmp_path / 'params_100.msgpack').exists()
    assert load_state(str(tmp_path / RESUME_FILE), RESUME_FORMAT)[1]['step'] == 63  # not the step-50 checkpoint
    resumed = train(run_args(tmp_path, resume=True), tiny_config())
    assert resumed.step == 100
    root, _ = expert_runs
    for name in ('train.csv', 'eval.csv'):
        assert without_time(read_csv(str(tmp_path / name))) == without_time(read_csv(str(root / 'a' / name)))
    params = [flax.serialization.msgpack_restore((d / 'params_100.msgpack').read_bytes()) for d in (tmp_path, root / 'a')]
    for x, y in zip(*(jax.tree_util.tree_leaves(p) for p in params), strict=True):
        np.testing.assert_array_equal(x, y)


def test_repeat_step_sums_two_env_steps_and_stops_at_the_time_limit():
    """One held action = the summed reward and displacement of the same two plain steps; a time limit inside
    the repeat ends it after one env step."""
    plain, repeated = (make_online_env('online-ant-xy-v0', seed=2, max_episode_steps=5) for _ in range(2))
    action = np.full(8, 0.3)
    steps = [plain.step(action) for _ in range(5)]
    rewards = [r for _, r, *_ in steps]
    disps = [info['displacement'] for *_, info in steps]
    held = [repeat_step(repeated, action, 2) for _ in range(3)]
    assert [n for *_, n in held] == [2, 2, 1] and held[-1][3] and not any(h[2] for h in held)
    np.testing.assert_allclose([h[1] for h in held], [rewards[0] + rewards[1], rewards[2] + rewards[3], rewards[4]])
    np.testing.assert_allclose([h[4] for h in held], [disps[0] + disps[1], disps[2] + disps[3], disps[4]])
    np.testing.assert_array_equal(held[-1][0], steps[-1][0])


def test_action_repeat_run_counts_env_steps_and_resumes_bit_for_bit(tmp_path):
    """--action_repeat=2, one update per action (train_interval 2), 31-step episodes (each one's last action held
    once): step counts stay in env steps, the buffer holds one transition per action, and a stopped run resumed
    matches one run in one go."""
    settings = dict(action_repeat=2, train_interval=2, max_episode_steps=31)
    run = train(run_args(tmp_path / 'a', **settings), tiny_config())
    assert run.step == 100 and run.buffer.size == 3 * 16 + 4  # 3 episodes of 16 actions, then 7 env steps
    steps = [r['step'] for r in read_csv(str(tmp_path / 'a' / 'train.csv'))]
    assert steps == [26, 51, 76, 100]  # the first env step at or past each multiple of 25
    # Updates from the first action ending at or past env step 40 (39 -> 41): one per even env step reached.
    assert int(run.agent.network.step) - 1 == 100 // 2 - 39 // 2
    evals = read_csv(str(tmp_path / 'a' / 'eval.csv'))
    assert {'evaluation/episode_return', 'evaluation_every_step/episode_return'} <= set(evals[0])
    stopped = train(run_args(tmp_path / 'b', **settings), tiny_config(), stop=StopAtStep(23))
    assert stopped.step < 100
    train(run_args(tmp_path / 'b', resume=True, **settings), tiny_config())
    for name in ('train.csv', 'eval.csv'):
        assert without_time(read_csv(str(tmp_path / 'b' / name))) == without_time(read_csv(str(tmp_path / 'a' / name)))
    params = [flax.serialization.msgpack_restore((tmp_path / d / 'params_100.msgpack').read_bytes()) for d in 'ab']
    for x, y in zip(*(jax.tree_util.tree_leaves(p) for p in params), strict=True):
        np.testing.assert_array_equal(x, y)
    with pytest.raises(ExpertTrainingError, match='action_repeat'):
        train(run_args(tmp_path / 'b', resume=True, train_steps=120), tiny_config())


@pytest.mark.e2e
def test_cli_maps_every_flag_and_fails_in_one_line(tmp_path):
    """The CLI path up to ``train`` (flags -> settings, agent overrides), on an error that stops before any work."""
    cmd = [sys.executable, os.path.join(ROOT, 'data_gen', 'train_expert.py'), f'--save_dir={tmp_path}', '--resume',
           '--agent.batch_size=8', '--agent.value_hidden_dims=(16, 16)']
    proc = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 2 and proc.stderr.strip().splitlines()[-1].startswith('error: --resume: no ')


def test_training_writes_run_directory(expert_runs):
    root, _ = expert_runs
    files = set(os.listdir(root / 'a'))
    assert {'flags.json', 'train.csv', 'eval.csv', 'params_50.msgpack', 'params_100.msgpack', 'resume.msgpack'} <= files
    assert not any(f.startswith('params_') and f.endswith('.pkl') for f in files)
    assert [r['step'] for r in read_csv(str(root / 'a' / 'train.csv'))] == [25, 50, 75, 100]
    evals = read_csv(str(root / 'a' / 'eval.csv'))
    assert [r['step'] for r in evals] == [100]
    assert {'evaluation/episode_return', 'evaluation/displacement_per_step'} <= set(evals[0])


def test_resume_continues_bit_for_bit(expert_runs):
    root, _ = expert_runs
    params = [flax.serialization.msgpack_restore((root / d / 'params_100.msgpack').read_bytes()) for d in ('a', 'b')]
    leaves = [jax.tree_util.tree_leaves(p) for p in params]
    assert len(leaves[0]) == len(leaves[1]) > 0
    for x, y in zip(*leaves):
        np.testing.assert_array_equal(x, y)
    logs = [without_time(read_csv(str(root / d / 'train.csv'))) for d in ('a', 'b')]
    assert logs[0] == logs[1]
    evals = [without_time(read_csv(str(root / d / 'eval.csv')))[-1] for d in ('a', 'b')]
    assert evals[0] == evals[1]
    with pytest.raises(ExpertTrainingError, match='nothing to continue'):
        train(run_args(root / 'empty', resume=True), tiny_config())
    with pytest.raises(ExpertTrainingError, match='already holds a run'):
        train(run_args(root / 'a'), tiny_config())


def test_resume_fills_agent_keys_added_since_the_run_was_written(tmp_path):
    train(run_args(tmp_path, train_steps=50), tiny_config())
    flags = json.loads((tmp_path / 'flags.json').read_text())
    del flags['agent']['init_temperature']  # a run written before the option existed
    (tmp_path / 'flags.json').write_text(json.dumps(flags))
    assert train(run_args(tmp_path, train_steps=60, resume=True), tiny_config()).step == 60
    with pytest.raises(ExpertTrainingError, match='settings differ'):
        train(run_args(tmp_path, train_steps=70, resume=True), tiny_config(init_temperature=0.5))


def test_obs_norm_statistics_come_from_the_warm_up_buffer(tmp_path):
    config = tiny_config(**TINY_SIMBA)
    run = train(run_args(tmp_path / 'norm', train_steps=60), config)
    warm_up = run.buffer.data['observations'][:40]  # start_training = 40 random-action steps
    stats = jax.device_get(run.agent.network.params['modules_obs_norm'])
    np.testing.assert_allclose(stats['mean'], warm_up.mean(0), rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(stats['std'], np.maximum(warm_up.std(0), 1e-2), rtol=1e-5)
    loaded, _ = load_expert(str(tmp_path / 'norm'), 60)
    obs = warm_up[:3]
    np.testing.assert_array_equal(loaded.sample_actions(obs, seed=jax.random.PRNGKey(0), temperature=0.0),
                                  run.agent.sample_actions(obs, seed=jax.random.PRNGKey(0), temperature=0.0))


def test_checkpoint_round_trip_gives_identical_actions(expert_runs):
    root, run_a = expert_runs
    loaded, flags = load_expert(str(root / 'a'), 100)
    assert flags['dims'] == {'obs_dim': 29, 'act_dim': 8} and loaded.config == run_a.agent.config
    obs = np.random.default_rng(0).normal(size=(4, 29)).astype(np.float32)
    for temperature in (0.0, 1.0):
        np.testing.assert_array_equal(loaded.sample_actions(obs, seed=jax.random.PRNGKey(0), temperature=temperature),
                                      run_a.agent.sample_actions(obs, seed=jax.random.PRNGKey(0),
                                                                 temperature=temperature))


def collect_two_episodes(maze, expert_dir, step, tmp_path, obs_dim, act_dim):
    """Two 20-step navigate episodes of ``maze`` (e.g. antmaze-medium-v0) with the expert at ``step``; its path."""
    path = str(tmp_path / maze.replace('-v0', '-navigate-v0.npz'))
    summary = generate(maze, 'navigate', 0.2, 2, 21, seed=0, save_path=path, restore_path=str(expert_dir),
                       restore_epoch=step, progress=False)
    train_set = ogbench.load_dataset(path)
    assert train_set['observations'].shape == (40, obs_dim) and train_set['actions'].shape == (40, act_dim)
    assert np.all(np.abs(train_set['actions']) <= 1) and summary['transitions'] == 40
    return path


def test_ant_collection_with_a_tiny_expert(expert_runs, tmp_path):
    root, _ = expert_runs
    path = collect_two_episodes('antmaze-medium-v0', root / 'a', 100, tmp_path, 29, 8)
    compact = ogbench.load_dataset(path, compact_dataset=True, add_info=True)
    assert compact['qpos'].shape == (42, 15) and compact['qvel'].shape == (42, 14)
    np.testing.assert_allclose(compact['observations'][:, :15], compact['qpos'], atol=1e-6)
    with pytest.raises(SystemExit, match='trained on online-ant-xy-v0'):
        generate('humanoidmaze-medium-v0', 'navigate', 0.2, 1, 5, seed=0, save_path=path,
                 restore_path=str(root / 'a'), restore_epoch=100, progress=False)


@pytest.mark.e2e
def test_humanoid_collection_with_a_tiny_simba_expert(tmp_path):
    """The humanoid chain with the SimBa switches on: train (fall_height), save, load by flags.json, collect."""
    config = tiny_config(**TINY_SIMBA)
    train(run_args(tmp_path / 'humanoid', env_name='online-humanoid-xy-v0', train_steps=60, fall_height=1.0), config)
    logged = read_csv(str(tmp_path / 'humanoid' / 'train.csv'))
    # --fall_height reaches the training env: episodes end at the fall (12-16 steps), not at the 30-step limit
    lengths = [r['training/episode_length'] for r in logged if r['training/episodes'] != '']
    assert len(lengths) >= 2 and all(length < 20 for length in lengths)
    with pytest.raises(ExpertTrainingError, match='fall_height'):
        train(run_args(tmp_path / 'humanoid', env_name='online-humanoid-xy-v0', train_steps=80, resume=True), config)
    collect_two_episodes('humanoidmaze-medium-v0', tmp_path / 'humanoid', 60, tmp_path, 69, 21)


# The committed experts (``envs.env_utils.EXPERTS``: maze body -> (directory, step)): the online env each was
# trained on, its input and action sizes; each directory holds ``reference_actions_<step>.npz``.
COMMITTED = dict(antmaze=('online-ant-xy-v0', 29, 8))


def reference_path(body):
    directory, step = EXPERTS[body]
    return os.path.join(ROOT, directory, f'reference_actions_{step}.npz')


def reference_inputs(env_name):
    """The 32 expert inputs of a reference file, as they were drawn.

    Body states of ``env_name`` (seed 0, uniformly random actions from ``default_rng(0)``, one state every 5
    steps), with the commanded direction replaced by a random unit vector from the same generator.
    """
    env = make_online_env(env_name, seed=0)
    ob, _ = env.reset()
    rng = np.random.default_rng(0)
    inputs = []
    while len(inputs) < 32:
        for _ in range(5):
            ob, _, terminated, truncated, _ = env.step(rng.uniform(-1, 1, env.action_space.shape[0]))
            if terminated or truncated:
                ob, _ = env.reset()
        direction = rng.standard_normal(2)
        inputs.append(np.concatenate([ob[:-2], direction / np.linalg.norm(direction)]))
    return np.asarray(inputs, np.float32)


def record_reference_actions(body, allow_pickle=False):
    """Rewrite a committed expert's reference file from the expert itself (the ant's actions were recorded from
    the original pickle ``params_400000.pkl`` before it became ``params_400000.msgpack``)."""
    directory, step = EXPERTS[body]
    agent, _ = load_expert(os.path.join(ROOT, directory), step, allow_pickle=allow_pickle)
    inputs = reference_inputs(COMMITTED[body][0])
    actions = np.asarray(agent.sample_actions(inputs, seed=jax.random.PRNGKey(0), temperature=0.0))
    np.savez_compressed(reference_path(body), inputs=inputs, actions=actions)


@pytest.mark.parametrize('body', sorted(COMMITTED))
def test_committed_expert_gives_its_recorded_actions(body):
    """The msgpack expert acts as recorded (for the ant: as the pickle it was converted from did; no pickle is
    needed), on inputs that :func:`reference_inputs` draws again.

    Equal to float32 rounding, not bit for bit: XLA's CPU kernels differ in the last bits between CPUs
    (the reference was recorded on one; an AMD EPYC and an Intel Xeon differ by up to 7e-7), while a
    wrong conversion (a swapped or transposed kernel, a missing layer) moves actions by O(0.1-1)."""
    directory, step = EXPERTS[body]
    assert os.path.exists(os.path.join(ROOT, directory, f'params_{step}.msgpack'))
    assert not os.path.exists(os.path.join(ROOT, directory, f'params_{step}.pkl'))
    reference = np.load(reference_path(body))
    env_name, obs_dim, act_dim = COMMITTED[body]
    assert reference['inputs'].shape == (32, obs_dim) and reference['actions'].shape == (32, act_dim)
    np.testing.assert_allclose(reference_inputs(env_name), reference['inputs'], rtol=0, atol=1e-5)
    agent, _ = load_expert(os.path.join(ROOT, directory), step)
    actions = agent.sample_actions(reference['inputs'], seed=jax.random.PRNGKey(0), temperature=0.0)
    np.testing.assert_allclose(np.asarray(actions), reference['actions'], rtol=0, atol=1e-5)


def oracle_progress(env, oracle, policy, init_ij, goal_ij, steps):
    """(metres moved along the oracle direction, BFS cells gained towards the goal) in ``steps`` steps.

    Each step's torso displacement is projected on that step's oracle direction (towards the BFS
    subgoal cell) and summed, so jitter and wandering cancel out and only progress along the oracle
    path counts.
    """
    u = env.unwrapped
    with ScopedNumpyRNG(0).active():
        ob, _ = env.reset(seed=0, options=dict(task_info=dict(init_ij=init_ij, goal_ij=goal_ij)))
        start, progress = u.get_xy().copy(), 0.0
        for _ in range(steps):
            xy = u.get_xy().copy()
            direction = oracle.direction(xy, u.cur_goal_xy)
            ob, *_ = env.step(np.asarray(policy(ob, direction), dtype=np.float64))
            progress += float((u.get_xy() - xy) @ direction)
    cells = bfs_distances(u.maze_map, goal_ij)
    return progress, int(cells[oracle.xy_to_ij(start)] - cells[oracle.xy_to_ij(u.get_xy())])


def test_ant_collection_with_the_committed_expert(tmp_path):
    """The committed ant expert (experts/ant) collects a valid file and walks towards its oracle subgoals.

    Progress is the torso's displacement along the oracle direction, summed over 100 noise-free steps
    (10 s of simulated time), from start cells at least 5 BFS cells from their goal. When this test
    was written the expert made 11.9-16.1 m of progress (4-5 cells closer to the goal) on the 6 pairs
    below, and uniformly random actions -0.8 to 0.3 m (0 cells), although their torso path was 4.1-6.0 m
    long: the earlier check (path length > 5 m in 100 steps) let random actions pass in 4 of the 6.
    """
    path = str(tmp_path / 'antmaze-medium-navigate-v0.npz')
    summary = generate('antmaze-medium-v0', 'navigate', 0.0, 2, 101, seed=0, save_path=path,
                       restore_path=ANT_EXPERT, restore_epoch=ANT_STEP, progress=False)
    data = ogbench.load_dataset(path, compact_dataset=True, add_info=True)
    assert data['observations'].shape == (202, 29) and summary['transitions'] == 200
    assert np.all(np.abs(data['actions']) <= 1) and np.all(np.isfinite(data['observations']))

    env = make_env('antmaze-medium-v0', terminate_at_goal=False, max_episode_steps=1000)
    oracle = MazeOracle.from_env(env)
    free = free_cells(env.unwrapped.maze_map)
    rng = np.random.default_rng(0)
    pairs = []
    while len(pairs) < 6:
        init_ij, goal_ij = free[rng.integers(len(free))], free[rng.integers(len(free))]
        if bfs_distances(env.unwrapped.maze_map, goal_ij)[init_ij] >= 5:
            pairs.append((init_ij, goal_ij))
    expert = make_body_policy('antmaze-medium-v0', ANT_EXPERT, ANT_STEP, env=env)
    action_rng = np.random.default_rng(0)
    for init_ij, goal_ij in pairs:
        progress, cells = oracle_progress(env, oracle, expert, init_ij, goal_ij, 100)
        assert progress > 6.0 and cells >= 2, (init_ij, goal_ij, progress, cells)
        progress, cells = oracle_progress(env, oracle, lambda ob, d: action_rng.uniform(-1, 1, 8), init_ij, goal_ij,
                                          100)
        assert progress < 2.0 and cells <= 0, ('random actions', init_ij, goal_ij, progress, cells)


# --- commands and report ------------------------------------------------------------------------------


def test_commands_sh_is_the_rendered_table():
    with open(os.path.join(ROOT, 'data_gen', 'commands.sh')) as f:
        assert f.read() == render_commands_sh(), 'regenerate: python data_gen/paper_datasets.py > data_gen/commands.sh'
    specs = paper_datasets()
    assert len(specs) == 22 and len({s['seed'] for _, s in specs}) == 22
    for name, spec in specs:
        assert env_name_from_dataset(name) == spec['env_name'] and spec['save_path'].endswith(f'/{name}.npz')
        _, noise = parse_dataset_type(name)
        assert noise in (None, 2.0, 30.0) and (noise is None) == (spec['noise'] in (0.2, 0.5))
    sizes = {name: spec['num_episodes'] * (spec['max_episode_steps'] - 1) for name, spec in specs}
    assert sizes['humanoidmaze-giant-navigate-v0'] == 4_000_000
    assert sizes['antmaze-giant-navigate_noise2-v0'] == sizes['pointmaze-medium-navigate-v0'] == 1_000_000


def test_missing_commands_name_only_absent_files(tmp_path, monkeypatch):
    monkeypatch.setenv('HOME', str(tmp_path))
    names = ['pointmaze-large-navigate-v0', 'pointmaze-large-navigate_noise30-v0']
    assert [c.split('--save_path=')[1] for c in missing_commands(names)] == [f'~/.ogbench/data/{n}.npz' for n in names]
    (tmp_path / '.ogbench' / 'data').mkdir(parents=True)
    (tmp_path / '.ogbench' / 'data' / f'{names[0]}.npz').write_bytes(b'')
    (only,) = missing_commands(names)
    assert '--noise=30 ' in only and '--seed=3 ' in only and only.split()[1] == 'data_gen/generate_locomaze.py'
    with pytest.raises(SystemExit, match='not a dataset of the paper: pointmaze-huge'):
        missing_commands(['pointmaze-huge-navigate-v0'])


def hand_file(path, episodes):
    """Episodes given as lists of cells (i, j); each row sits at its cell's centre (x = 4j - 4, y = 4i - 4)."""
    xy = np.array([[4 * j - 4, 4 * i - 4] for cells in episodes for i, j in cells], np.float32)
    terminals = np.zeros(len(xy), bool)
    terminals[np.cumsum([len(c) for c in episodes]) - 1] = True
    np.savez(path, observations=xy, actions=np.zeros_like(xy), terminals=terminals, qpos=xy, qvel=np.zeros_like(xy))
    return str(path)


def test_report_numbers_on_a_hand_made_file(tmp_path):
    a = hand_file(tmp_path / 'pointmaze-medium-navigate-v0.npz', [[(1, 1), (1, 2), (2, 2)], [(6, 6)] * 3])
    b = hand_file(tmp_path / 'pointmaze-medium-navigate_noise30-v0.npz', [[(1, 1)] * 4])
    figure = str(tmp_path / 'cells.png')
    s, t = report([a, b], figure_path=figure)
    assert (s['rows'], s['episodes'], s['transitions']) == (6, 2, 4)
    assert (s['cells_per_episode_mean'], s['cells_per_episode_min'], s['cells_per_episode_max']) == (2.0, 1, 3)
    assert s['free_cells'] == 26 and s['visited_free_cells'] == 4 and s['coverage'] == 4 / 26
    assert s['counts'][6, 6] == 3 and s['counts'][1, 2] == 1 and s['counts'].sum() == 6 and s['rows_in_walls'] == 0
    assert s['top10pct_cell_share'] == 5 / 6  # the 3 most visited of 26 cells: 3 + 1 + 1 rows
    assert t['coverage'] == 1 / 26 and t['cells_per_episode_mean'] == 1.0
    assert os.path.getsize(figure) > 10_000
    c = hand_file(tmp_path / 'pointmaze-large-navigate-v0.npz', [[(1, 1)]])
    with pytest.raises(ValueError, match='another maze'):
        report([a, c])


def test_checksums_record_then_verify(tmp_path, monkeypatch):
    """--record writes a file's sha256; --verify says 'same' for it, 'differs' once a byte changes, and
    'unrecorded' for a file it never saw."""
    from data_gen import paper_datasets as pd
    a, b = tmp_path / 'a.npz', tmp_path / 'b.npz'
    a.write_bytes(b'first file')
    (tmp_path / 'a-val.npz').write_bytes(b'its validation split')
    b.write_bytes(b'second file')
    monkeypatch.setattr(pd, 'paper_datasets', lambda: [('A', dict(save_path=str(a))), ('B', dict(save_path=str(b)))])
    table = tmp_path / 'checksums.sha256'
    pd.record_checksums(['A'], path=str(table))
    assert len(table.read_text().splitlines()) == 2  # train and -val
    assert pd.verify_checksums(['A', 'B'], path=str(table)) == [('a.npz', 'same'), ('a-val.npz', 'same'),
                                                                ('b.npz', 'unrecorded')]
    a.write_bytes(b'first filf')
    assert pd.verify_checksums(['A'], path=str(table))[0] == ('a.npz', 'differs')
    with pytest.raises(SystemExit, match='not a dataset of the paper'):
        pd.verify_checksums(['C'], path=str(table))


def test_expert_curves_divide_by_the_episode_length_and_draw_the_runs(tmp_path):
    from data_gen import expert_curves
    run = tmp_path / 'run'
    run.mkdir()
    (run / 'train.csv').write_text('step,training/episode_return,training/episode_length\n10,6.0,1000\n20,3.0,15\n'
                                   '30,,\n')
    (run / 'eval.csv').write_text('step,evaluation/episode_return,evaluation/episode_length\n20,8.0,1000\n')
    assert expert_curves.reward_per_step(str(run)) == {'train': [(10, 0.006), (20, 0.2)], 'eval': [(20, 0.008)]}
    expert_curves.main([str(run), '--out', str(tmp_path / 'figs' / 'curves.png')])
    assert (tmp_path / 'figs' / 'curves.png').stat().st_size > 0
    with pytest.raises(SystemExit):
        expert_curves.main([str(tmp_path), '--out', str(tmp_path / 'x.png')])
