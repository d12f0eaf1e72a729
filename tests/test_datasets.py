"""Dataset layouts and goal relabelling (OGBench semantics): the one sampler against distributions computed by
hand (goal mixture shares, geometric offsets, episode bounds, subgoal steps)."""

import jax
import numpy as np
import ogbench
import pytest

from tests.helpers import toy_rows, write_npz
from utils.datasets import load_dataset
from utils.datasets import Dataset, GCSampler, HGCSampler, device_arrays, to_layout


def sampler_config(**overrides):
    c = dict(discount=0.99, value_p_curgoal=0.2, value_p_trajgoal=0.5, value_p_randomgoal=0.3, value_geom_sample=True,
             actor_p_curgoal=0.0, actor_p_trajgoal=1.0, actor_p_randomgoal=0.0, actor_geom_sample=False,
             gc_negative=True, subgoal_steps=3)
    c.update(overrides)
    return c


def idx_of(x):
    return np.asarray(x)[..., 0].astype(np.int64)


# --- layouts -----------------------------------------------------------------------------------


def test_compact_layout_matches_hand_example(toy_file):
    d = load_dataset(toy_file, compact_dataset=True)
    np.testing.assert_array_equal(idx_of(d['observations']), np.arange(10))
    np.testing.assert_array_equal(d['terminals'], [0, 0, 0, 1, 1, 0, 0, 0, 1, 1])
    np.testing.assert_array_equal(d['valids'], [1, 1, 1, 1, 0, 1, 1, 1, 1, 0])
    np.testing.assert_array_equal(d.valid_idxs, [0, 1, 2, 3, 5, 6, 7, 8])
    # Trajectory end of every valid row is the episode's last valid transition (row 3 or 8).
    np.testing.assert_array_equal(d.traj_ends[d.valid_idxs], [3, 3, 3, 3, 8, 8, 8, 8])
    np.testing.assert_array_equal(idx_of(d.next_observations(d.valid_idxs)), d.valid_idxs + 1)


def test_regular_layout_matches_hand_example(toy_file):
    d = load_dataset(toy_file, compact_dataset=False)
    np.testing.assert_array_equal(idx_of(d['observations']), [0, 1, 2, 3, 5, 6, 7, 8])
    np.testing.assert_array_equal(idx_of(d['next_observations']), [1, 2, 3, 4, 6, 7, 8, 9])
    np.testing.assert_array_equal(d['terminals'], [0, 0, 0, 1, 0, 0, 0, 1])
    np.testing.assert_array_equal(d.traj_ends, [3, 3, 3, 3, 7, 7, 7, 7])


@pytest.mark.parametrize('compact', [True, False])
def test_layouts_match_ogbench_loader(toy_file, compact):
    ours = load_dataset(toy_file, compact_dataset=compact)
    theirs = ogbench.load_dataset(toy_file, compact_dataset=compact)
    assert set(theirs) <= set(ours)
    for k, v in theirs.items():
        np.testing.assert_array_equal(ours[k], v, err_msg=k)


def test_dataset_without_final_terminal_is_rejected():
    rows = toy_rows([5, 5])
    rows['terminals'][-1] = False
    with pytest.raises(ValueError, match='terminal'):
        Dataset(dict(observations=rows['observations'], actions=rows['actions'], terminals=rows['terminals']))


# --- goal sampling ----------------------------------------------------------------------------


def big_dataset(num_episodes=200, length=50):
    rows = toy_rows([length] * num_episodes)
    from utils.datasets import to_layout
    return Dataset(to_layout(rows, compact_dataset=True))


def sample(dataset, config, n, hierarchical=False, seed=0):
    cls = HGCSampler if hierarchical else GCSampler
    batch = jax.jit(cls(config).sample, static_argnums=0)(n, jax.random.PRNGKey(seed), device_arrays(dataset))
    return {k: np.asarray(v) for k, v in batch.items()}


def goal_types(dataset, batch, key):
    """Share of (current, future in trajectory, other) goals."""
    i, g = idx_of(batch['observations']), idx_of(batch[key])
    same_traj_future = (g > i) & (g <= dataset.traj_ends[i])
    return np.mean(g == i), np.mean(same_traj_future), np.mean(~(g == i) & ~same_traj_future)


def test_value_goal_mixture_frequencies():
    d = big_dataset()
    batch = sample(d, sampler_config(), 40000)
    cur, traj, other = goal_types(d, batch, 'value_goals')
    # A random goal lands in the same trajectory about 1/200 of the time; current goals also come
    # from trajectory goals drawn at the last transition (offset clipped to 0).
    assert abs(cur - 0.2) < 0.02 and abs(traj - 0.5) < 0.02 and abs(other - 0.3) < 0.02, (cur, traj, other)
    success = idx_of(batch['observations']) == idx_of(batch['value_goals'])
    np.testing.assert_array_equal(batch['rewards'], success - 1.0)
    np.testing.assert_array_equal(batch['masks'], 1.0 - success)


def test_current_goal_probability_one():
    d = big_dataset(20, 20)
    c = sampler_config(value_p_curgoal=1.0, value_p_trajgoal=0.0, value_p_randomgoal=0.0)
    batch = sample(d, c, 2000)
    np.testing.assert_array_equal(idx_of(batch['value_goals']), idx_of(batch['observations']))
    assert np.all(batch['rewards'] == 0) and np.all(batch['masks'] == 0)


def test_geometric_offsets_stay_in_trajectory_with_the_right_mean():
    d = big_dataset(10, 3000)
    c = sampler_config(discount=0.9, value_p_curgoal=0.0, value_p_trajgoal=1.0, value_p_randomgoal=0.0)
    batch = sample(d, c, 40000)
    i, g = idx_of(batch['observations']), idx_of(batch['value_goals'])
    end = d.traj_ends[i]
    assert np.all(g <= end) and np.all((g > i) | (i == end))
    far = end - i > 200  # truncation is negligible there
    assert abs(np.mean(g[far] - i[far]) - 10.0) < 0.3  # mean of Geometric(0.1) on {1, 2, ...}


def test_uniform_future_goals_give_ends_half_weight():
    """OGBench's rounded uniform on (i, end], for the flat actor's goals and the high-level actor's alike."""
    d = big_dataset(2000, 5)  # episodes of 4 valid rows: from row 0 the end is 3 rows ahead
    c = sampler_config(actor_p_trajgoal=1.0)
    for hierarchical, key in ((False, 'actor_goals'), (True, 'high_actor_goals')):
        batch = sample(d, c, 60000, hierarchical=hierarchical)
        i, g = idx_of(batch['observations']), idx_of(batch[key])
        first = (i % 5) == 0
        freq = np.bincount(g[first] - i[first], minlength=4)[1:] / first.sum()
        np.testing.assert_allclose(freq, [0.25, 0.5, 0.25], atol=0.02)
        last = i == d.traj_ends[i]
        np.testing.assert_array_equal(g[last], i[last])


def test_final_state_is_never_sampled_or_a_goal():
    d = big_dataset(50, 7)
    final_rows = set(np.nonzero(d['valids'] == 0)[0])
    batch = sample(d, sampler_config(), 20000, hierarchical=True)
    for key in ('observations', 'value_goals', 'low_actor_goals', 'high_actor_goals', 'high_actor_targets'):
        assert not final_rows & set(idx_of(batch[key])), key


def test_hierarchical_subgoals():
    d = big_dataset(100, 30)
    k = 3
    batch = sample(d, sampler_config(subgoal_steps=k), 20000, hierarchical=True)
    i = idx_of(batch['observations'])
    end = d.traj_ends[i]
    np.testing.assert_array_equal(idx_of(batch['low_actor_goals']), np.minimum(i + k, end))
    g, t = idx_of(batch['high_actor_goals']), idx_of(batch['high_actor_targets'])
    np.testing.assert_array_equal(t, np.minimum(i + k, g))  # trajectory branch only (p_random = 0)
    batch = sample(d, sampler_config(subgoal_steps=k, actor_p_randomgoal=1.0, actor_p_trajgoal=0.0), 20000,
                   hierarchical=True)
    i = idx_of(batch['observations'])
    np.testing.assert_array_equal(idx_of(batch['high_actor_targets']), np.minimum(i + k, d.traj_ends[i]))
    assert goal_types(d, batch, 'high_actor_goals')[2] > 0.95


def test_geometric_offsets_follow_the_geometric_law_and_random_goals_the_valid_rows():
    """P(offset = j) = p (1 - p)^(j - 1) with p = 1 - discount, far from an episode's end; a random goal is any
    valid row with equal chance (never an episode's final state)."""
    d = big_dataset(10, 3000)
    c = sampler_config(discount=0.8, value_p_curgoal=0.0, value_p_trajgoal=1.0, value_p_randomgoal=0.0)
    batch = sample(d, c, 60000)
    i, g = idx_of(batch['observations']), idx_of(batch['value_goals'])
    far = d.traj_ends[i] - i > 100
    freq = np.bincount(g[far] - i[far], minlength=6)[1:6] / far.sum()
    np.testing.assert_allclose(freq, 0.2 * 0.8 ** np.arange(5), atol=0.01)
    c = sampler_config(value_p_curgoal=0.0, value_p_trajgoal=0.0, value_p_randomgoal=1.0)
    g = idx_of(sample(big_dataset(4, 6), c, 40000)['value_goals'])
    np.testing.assert_allclose(np.bincount(g, minlength=24) / len(g),
                               np.where(np.arange(24) % 6 == 5, 0, 1 / 20), atol=0.006)


def test_a_batch_holds_each_row_s_successor_terminal_and_reward_in_float32():
    """next_observations is row t + 1 (compact: the next stored row; regular: the stored successor), terminals
    and rewards are the row's, float32; gc_negative=False gives rewards = success."""
    for compact in (True, False):  # 100 valid rows, each drawn ~200 times (the last one included)
        d = Dataset(to_layout(toy_rows([6] * 20), compact_dataset=compact))
        batch = sample(d, sampler_config(gc_negative=False), 20000)
        i = idx_of(batch['observations'])
        np.testing.assert_array_equal(idx_of(batch['next_observations']), i + 1)
        rows = np.searchsorted(idx_of(d['observations']), i)  # where each sampled row is stored
        np.testing.assert_array_equal(batch['terminals'], d['terminals'][rows])
        np.testing.assert_array_equal(batch['actions'], d['actions'][rows])
        success = i == idx_of(batch['value_goals'])
        np.testing.assert_array_equal(batch['rewards'], success.astype(np.float32))
        assert {batch[k].dtype for k in ('terminals', 'rewards', 'masks')} == {np.dtype(np.float32)}
        assert batch['terminals'].any() and success.any()


def test_high_level_goals_mix_random_and_geometric_future_goals():
    """HGCSampler: a random goal with probability actor_p_randomgoal, else a future state of the trajectory at a
    geometric offset (actor_geom_sample) whose law is p (1 - p)^(j - 1), p = 1 - discount."""
    d = big_dataset(10, 3000)
    c = sampler_config(discount=0.8, actor_geom_sample=True, actor_p_randomgoal=0.3, actor_p_trajgoal=0.7)
    batch = sample(d, c, 60000, hierarchical=True)
    i, g = idx_of(batch['observations']), idx_of(batch['high_actor_goals'])
    same_episode = idx_of(batch['observations'][:, 1:]) == idx_of(batch['high_actor_goals'][:, 1:])
    assert abs(np.mean(~same_episode) - 0.3 * 0.9) < 0.01  # a random goal lands in another of the 10 episodes
    future = same_episode & (g > i) & (g - i < 50)  # (a random goal this close is rare: 49 rows of 29990)
    far = d.traj_ends[i] - i > 100
    freq = np.bincount((g - i)[future & far], minlength=6)[1:6] / np.sum(far)
    np.testing.assert_allclose(freq, 0.7 * 0.2 * 0.8 ** np.arange(5), atol=0.01)


def test_the_dual_sampler_draws_each_half_from_its_own_dataset():
    """DualSampler: D_high's batch with the hierarchical keys, and batch['suboptimal'] from D_low alone, of
    suboptimal_batch_size rows, flat (actor_goals) unless the low actor trains on D_low too (low_actor_data='both':
    then D_low's batch carries the subgoal keys, s_{min(t+k, end)} of its own episodes)."""
    from utils.datasets import DualSampler

    def marked(lengths, mark):
        rows = toy_rows(lengths, obs_dim=3)
        rows['observations'][:, 2] = mark
        return device_arrays(Dataset(to_layout(rows)))
    data = dict(high=marked([20] * 30, 0), low=marked([15] * 40, 1))
    cases = (('high', {'actor_goals'}, 7), ('both', {'low_actor_goals', 'high_actor_goals'}, 7),
             ('high', {'actor_goals'}, None))
    for low_actor_data, low_keys, low_size in cases:
        config = sampler_config(dataset_class='HGCDataset', suboptimal_batch_size=low_size,
                                low_actor_data=low_actor_data)
        sampler = DualSampler(config)
        batch = jax.tree_util.tree_map(np.asarray, sampler.sample(64, jax.random.PRNGKey(0), data))
        assert sampler.hierarchical and {'low_actor_goals', 'high_actor_targets'} <= set(batch)
        low = batch.pop('suboptimal')
        assert all(v.shape[0] == 64 for v in batch.values())
        assert all(v.shape[0] == (low_size or 64) for v in low.values())  # unset: the batch size
        assert low_keys <= set(low) and not ({'low_actor_goals', 'actor_goals'} - low_keys) & set(low)
        for half, mark in ((batch, 0), (low, 1)):
            assert all((v[:, 2] == mark).all() for v in half.values() if v.ndim == 2 and v.shape[1] == 3)
        if low_actor_data == 'both':
            t = idx_of(low['observations'])
            np.testing.assert_array_equal(idx_of(low['low_actor_goals']), np.minimum(t + 3, (t // 15) * 15 + 13))


def test_goal_mixture_must_sum_to_one():
    from agents.config_bounds import check_goal_mixture
    with pytest.raises(ValueError, match='sum to 1'):
        check_goal_mixture(sampler_config(value_p_curgoal=0.5), 'value')
    check_goal_mixture(sampler_config(), 'value')


def test_a_one_dataset_agent_given_d_low_trains_on_the_merge():
    """utils.data_setup.assemble: without decoupled_datasets, D_low is appended to D_high (the "HIQL merged" arm
    of Table 3), whole episodes kept; with it (DreamHIQL), the two stay apart."""
    from agents.dream_hiql import get_config as dream_config
    from agents.hiql import get_config as hiql_config
    from tests.helpers import toy_rows
    from utils.data_setup import assemble
    high, low = (Dataset(to_layout(toy_rows(lengths, seed=s))) for lengths, s in (([6, 9], 0), ([7, 5, 8], 1)))
    merged = assemble(hiql_config(), high, low)
    assert merged.summary['mode'] == 'merged' and merged.summary['merged_transitions'] == (6 + 9 + 7 + 5 + 8) - 5
    obs = np.asarray(merged.data['observations'])
    np.testing.assert_array_equal(obs[:len(high['observations'])], high['observations'])  # D_high's rows first
    np.testing.assert_array_equal(obs[len(high['observations']):], low['observations'])
    assert assemble(hiql_config(), high).summary['mode'] == 'single'
    apart = assemble(dream_config(), high, low)
    assert apart.summary['mode'] == 'decoupled' and set(apart.data) == {'high', 'low'}


def test_a_preset_fills_only_what_the_command_line_leaves():
    from agents.hiql import get_config
    from utils.presets import PRESETS, apply_agent_preset
    config = get_config()
    config.batch_size = 16
    changed = apply_agent_preset('cpu', config, {'batch_size', 'lr'})
    assert config.batch_size == 16 and 'batch_size' not in changed  # the command line wins
    assert config.value_hidden_dims == PRESETS['cpu']['agent']['value_hidden_dims'] == changed['value_hidden_dims']
    assert 'novelty_hidden_dims' not in changed  # HIQL has no novelty network
    with pytest.raises(ValueError, match='Unknown --preset'):
        apply_agent_preset('gpu', get_config())


def test_make_env_and_datasets_reads_the_named_files(tmp_path):
    """OGBench's helper: the environment of the dataset's maze, the training file and its -val file (None
    when there is none), in the compact layout by default."""
    from tests.helpers import write_npz
    from utils.datasets import make_env_and_datasets
    name = 'pointmaze-medium-navigate-v0'
    write_npz(tmp_path / f'{name}.npz', toy_rows([5, 5]))
    env, train, val = make_env_and_datasets(name, dataset_dir=str(tmp_path))
    assert env.unwrapped.spec.id == 'pointmaze-medium-v0' and val is None
    assert len(train['observations']) == 10 and 'next_observations' not in train and 'valids' in train
    write_npz(tmp_path / f'{name}-val.npz', toy_rows([4]))
    _, train, val = make_env_and_datasets(name, dataset_dir=str(tmp_path), compact_dataset=False)
    assert len(val['observations']) == 3 and 'next_observations' in val  # regular layout: rows with a successor
    assert make_env_and_datasets(name, dataset_dir=str(tmp_path), env_only=True).unwrapped.spec.id == \
        'pointmaze-medium-v0'


# --- a bad file is one DatasetError naming the file and the command that remakes it ------------------------


def _bad(rows_change):
    def make(tmp_path, name):
        rows = toy_rows([3, 4])
        rows_change(rows)
        return write_npz(tmp_path / f'{name}.npz', rows)
    return make


def _nan_at(key, row, shape=None):
    def change(rows):
        if shape is not None:
            rows[key] = np.zeros(shape, np.float32)
        rows[key][row] = np.nan if key == 'observations' else np.inf
    return change


BAD_FILES = {
    'missing': (lambda tmp_path, name: str(tmp_path / f'{name}.npz'), 'does not exist; make it with: '),
    'no actions': (lambda tmp_path, name: write_npz(tmp_path / f'{name}.npz', {
        k: v for k, v in toy_rows([3]).items() if k != 'actions'}), "lacks keys ['actions']; regenerate it with: "),
    'not a zip': (lambda tmp_path, name: (tmp_path / f'{name}.npz').write_bytes(b'PK\x03\x04 broken') and
                  str(tmp_path / f'{name}.npz'), 'is corrupted or truncated (BadZipFile: '),
    'empty': (_bad(lambda r: r.update({k: v[:0] for k, v in r.items()})), 'is empty; regenerate it with: '),
    'flat observations': (_bad(lambda r: r.update(observations=r['observations'][:, 0])),
                          'has observations of shape (7,), actions (7, 2) and terminals (7,)'),
    'flat actions': (_bad(lambda r: r.update(actions=r['actions'][:, 0])), 'actions (7,) and terminals (7,)'),
    '2-d terminals': (_bad(lambda r: r.update(terminals=r['terminals'][:, None])), 'and terminals (7, 1); expected'),
    'short actions': (_bad(lambda r: r.update(actions=r['actions'][:5])), 'has 7 observations, 5 actions and 7 '
                      'terminals'),
    'text observations': (_bad(lambda r: r.update(observations=r['observations'].astype(str))),
                          ': observations has dtype <U32, expected a numeric type.'),
    'text actions': (_bad(lambda r: r.update(actions=r['actions'].astype(str))), ': actions has dtype <U32'),
    'nan observation': (_bad(_nan_at('observations', 4)), ': observations contains NaN or inf (first at row 4).'),
    'inf in an image': (_bad(_nan_at('observations', 5, (7, 2, 2))), 'contains NaN or inf (first at row 5).'),
    'inf action': (_bad(_nan_at('actions', 2)), ': actions contains NaN or inf (first at row 2).'),
    'text terminals': (_bad(lambda r: r.update(terminals=r['terminals'].astype(str))),
                       ': terminals has dtype <U5, expected bool.'),
    'cut last episode': (_bad(lambda r: r['terminals'].__setitem__(-1, False)), 'does not end with a terminal'),
}


@pytest.mark.parametrize('case', sorted(BAD_FILES))
def test_each_bad_file_is_one_line_naming_it_and_its_command(case, tmp_path):
    from envs.env_utils import DatasetError, generate_command
    name = 'antmaze-large-navigate_noise2-v0'  # a noisy file: the command must carry its own noise level
    make, fragment = BAD_FILES[case]
    path = make(tmp_path, name)
    with pytest.raises(DatasetError) as e:
        load_dataset(path, name)
    message = str(e.value)
    assert '\n' not in message and message.startswith(f'Dataset file {path}') and fragment in message, message
    assert message.endswith(generate_command(name, path)) and '--noise=2 ' in message, message


def test_integer_observations_and_actions_load_as_float32(tmp_path):
    rows = toy_rows([3, 4])
    rows['observations'], rows['actions'] = rows['observations'].astype(np.int64), np.ones((7, 2), np.int32)
    d = load_dataset(write_npz(tmp_path / 'int.npz', rows))
    assert d['observations'].dtype == np.float32 and d['actions'].dtype == np.float32


def test_add_info_keeps_qpos_and_qvel(toy_file):
    d = load_dataset(toy_file, add_info=True)
    np.testing.assert_array_equal(d['qpos'], toy_rows([5, 5])['qpos'])
    assert d['qpos'].dtype == d['qvel'].dtype == np.float32
    assert not {'qpos', 'qvel'} & set(load_dataset(toy_file))


def test_to_layout_defaults_to_compact_without_info_and_float32_terminals():
    rows = toy_rows([5, 5])
    d = to_layout(rows)
    assert 'valids' in d and 'next_observations' not in d and 'qpos' not in d
    for layout in (d, to_layout(rows, compact_dataset=False)):
        assert layout['terminals'].dtype == np.float32


# --- whole episodes: bounds, subsets, merging -----------------------------------------------------------------


@pytest.mark.parametrize('compact, bounds', [(True, [[0, 3], [3, 7], [7, 12]]), (False, [[0, 2], [2, 5], [5, 9]])])
def test_episode_bounds_by_hand(tmp_path, compact, bounds):
    from utils.datasets import episode_bounds
    d = load_dataset(write_npz(tmp_path / 'e.npz', toy_rows([3, 4, 5])), compact_dataset=compact)
    np.testing.assert_array_equal(episode_bounds(d), bounds)  # regular: one row fewer per episode


@pytest.mark.parametrize('compact', [True, False])
def test_take_episodes_counts_transitions_and_takes_all_when_asked_for_all(tmp_path, compact):
    from utils.datasets import take_episodes
    d = load_dataset(write_npz(tmp_path / 'e.npz', toy_rows([3, 4, 5])), compact_dataset=compact)
    everything, chosen = take_episodes(d, 9, seed=0)  # 2 + 3 + 4 transitions in both layouts
    np.testing.assert_array_equal(chosen, [0, 1, 2])
    assert everything.num_transitions() == 9 and everything.size == d.size
    with pytest.raises(ValueError, match='Asked for 10 suboptimal transitions but the dataset holds only 9;'):
        take_episodes(d, 10, seed=0)
    part, chosen = take_episodes(d, 4, seed=0)  # episodes in a seeded order until they hold >= 4 transitions
    per_episode = np.array([2, 3, 4])
    assert part.num_transitions() == per_episode[chosen].sum() >= 4 and len(chosen) < 3


def test_merged_datasets_keep_only_the_keys_both_have():
    from utils.datasets import concatenate_datasets
    a, b = toy_rows([3]), toy_rows([2])
    del b['qpos']
    merged = concatenate_datasets(Dataset(a), Dataset(b))
    assert 'qpos' not in merged and merged.size == 5
    np.testing.assert_array_equal(merged['terminals'], [0, 0, 1, 0, 1])


def test_the_noisy_batch_has_its_own_size_when_set():
    from utils.datasets import DualSampler
    config = sampler_config(dataset_class='GCDataset', suboptimal_batch_size=7)
    assert DualSampler(config).low_batch_size(32) == 7
    assert DualSampler(sampler_config(dataset_class='GCDataset')).low_batch_size(32) == 32


def test_integer_terminals_load_and_a_missing_file_without_a_name_names_pointmaze_medium(tmp_path):
    from envs.env_utils import DatasetError, generate_command
    rows = toy_rows([3, 4])
    rows['terminals'] = rows['terminals'].astype(np.int64)
    np.testing.assert_array_equal(load_dataset(write_npz(tmp_path / 'i.npz', rows))['terminals'][[2, 3]], [1, 0])
    missing = str(tmp_path / 'nothing.npz')
    with pytest.raises(DatasetError) as e:
        load_dataset(missing)
    assert str(e.value).endswith(generate_command('pointmaze-medium-navigate-v0', missing))


def test_make_env_and_datasets_passes_its_options_on(tmp_path):
    from utils.datasets import make_env_and_datasets
    name = 'pointmaze-medium-navigate-v0'
    write_npz(tmp_path / f'{name}.npz', toy_rows([5, 5]))
    write_npz(tmp_path / f'{name}-val.npz', toy_rows([4]))
    env, train, val = make_env_and_datasets(name, dataset_dir=str(tmp_path), max_episode_steps=7)
    assert env.spec.max_episode_steps == 7
    assert 'valids' in val and not {'qpos', 'qvel'} & (set(train) | set(val))  # compact, no info by default
    _, train, val = make_env_and_datasets(name, dataset_dir=str(tmp_path), add_info=True)
    assert {'qpos', 'qvel'} <= set(train) and {'qpos', 'qvel'} <= set(val)
    other = tmp_path / 'elsewhere'
    other.mkdir()
    path = write_npz(other / 'mine.npz', toy_rows([2, 2, 2]))
    _, train, val = make_env_and_datasets(name, dataset_dir=str(tmp_path), dataset_path=path)
    assert train.size == 6 and val is None  # mine-val.npz does not exist
