"""The evaluation's success rule on scripted episodes: success is the final step's ``info['success']``, so an
episode that runs out of time scores 0, even one that passed through its goal on the way."""

import numpy as np

from utils.evaluation import evaluate, run_episodes


class Space:
    def seed(self, seed):
        pass


class ScriptedEnv:
    """Episodes of ``limit`` steps; ``info['success']`` is 1 at the steps in ``success_at`` only, and the
    episode ends early (terminated, at the goal) at ``goal_at`` if given."""

    def __init__(self, limit, success_at=(), goal_at=None):
        self.limit, self.success_at, self.goal_at, self.t = limit, set(success_at), goal_at, 0
        self.action_space = Space()

    @property
    def unwrapped(self):
        return self

    def reset(self, seed=None, options=None):
        self.t = 0
        return np.zeros(2, np.float32), {'goal': np.ones(2, np.float32)}

    def step(self, action):
        self.t += 1
        at_goal = self.t == self.goal_at
        success = float(at_goal or self.t in self.success_at)
        return np.full(2, self.t, np.float32), 0.0, at_goal, self.t >= self.limit and not at_goal, \
            {'success': success}


class Still:
    def sample_actions(self, observations, goals, seed=None, temperature=0.0):
        return np.zeros_like(np.asarray(observations))


def test_a_timed_out_episode_scores_zero_even_after_passing_its_goal():
    envs = [ScriptedEnv(limit=7, success_at=(3,)), ScriptedEnv(limit=7)]
    success, length = run_episodes(Still(), envs, 1, np.arange(2), seed=0, temperature=0.0)
    np.testing.assert_array_equal(success, [0.0, 0.0])
    np.testing.assert_array_equal(length, [7, 7])


def test_an_episode_that_reaches_its_goal_scores_one_and_stops_there():
    envs = [ScriptedEnv(limit=7, goal_at=4), ScriptedEnv(limit=7)]
    success, length = run_episodes(Still(), envs, 1, np.arange(2), seed=0, temperature=0.0)
    np.testing.assert_array_equal(success, [1.0, 0.0])
    np.testing.assert_array_equal(length, [4, 7])
    assert evaluate(Still(), envs, 1, num_episodes=2) == {'success': 0.5, 'episode_length': 5.5}


class TwoTaskEnv(ScriptedEnv):
    """Task 1 reaches its goal at step 2, task 2 runs out of time after 5 steps."""

    num_tasks = 2
    task_infos = [{'task_name': 'task1'}, {'task_name': 'task2'}]

    def __init__(self):
        super().__init__(limit=5)

    def reset(self, seed=None, options=None):
        self.goal_at = 2 if options['task_id'] == 1 else None
        return super().reset(seed, options)


def test_every_task_is_scored_under_ogbench_names_and_overall_is_their_mean():
    from utils.evaluation import evaluate_all_tasks
    metrics = evaluate_all_tasks(Still(), [TwoTaskEnv(), TwoTaskEnv()], num_episodes=3)
    assert metrics == {'evaluation/task1_success': 1.0, 'evaluation/task1_episode_length': 2.0,
                       'evaluation/task2_success': 0.0, 'evaluation/task2_episode_length': 5.0,
                       'evaluation/overall_success': 0.5}
    only_second = evaluate_all_tasks(Still(), [TwoTaskEnv()], num_episodes=1, eval_tasks=[2])
    assert only_second == {'evaluation/task2_success': 0.0, 'evaluation/task2_episode_length': 5.0,
                           'evaluation/overall_success': 0.0}


# --- seeds, arguments and randomness reach each episode as the protocol says ------------------------------


def test_episode_seeds_are_pinned():
    """The committed runs' evaluation episodes start from these seeds (a change would re-draw every episode)."""
    from utils.evaluation import episode_seed
    assert [episode_seed(0, 1, 0), episode_seed(0, 1, 1), episode_seed(3, 2, 0), episode_seed(123456, 5, 49)] == \
        [1817441348, 901243215, 960329833, 1328935908]


class RecordingSpace(Space):
    def __init__(self, log):
        self.log = log

    def seed(self, seed):
        self.log.append(('action_space.seed', seed))


class RecordingEnv(ScriptedEnv):
    """Logs resets (seed, options) and actions; the goal and observations are float64, each episode's start is
    its reset seed; with ``teleport`` it draws from numpy's global RNG at every step, as teleport mazes do."""

    def __init__(self, limit, teleport=False):
        super().__init__(limit)
        self.log, self.actions = [], []
        self.action_space = RecordingSpace(self.log)
        self._teleport_info = {} if teleport else None
        self.draws = []

    def reset(self, seed=None, options=None):
        self.log.append(('reset', seed, options))
        self.t = 0
        return np.full(2, seed, np.float64), {'goal': np.array([seed, -1.0])}

    def step(self, action):
        self.actions.append(np.array(action))
        if self._teleport_info is not None:
            self.draws.append(np.random.random())
        return super().step(action)


class RecordingAgent:
    """Returns ``value`` actions and logs what it was called with."""

    def __init__(self, value=0.0):
        self.value, self.calls = value, []

    def sample_actions(self, observations, goals, seed=None, temperature=1.0):
        self.calls.append(dict(observations=np.array(observations), goals=np.array(goals), seed=seed,
                               temperature=temperature))
        return np.full((len(observations), 2), self.value, np.float32)


def test_each_episode_is_reset_with_its_own_seed_and_task_and_acted_with_its_keys():
    import jax
    from utils.evaluation import episode_seed
    envs, agent = [RecordingEnv(limit=3), RecordingEnv(limit=3)], RecordingAgent()
    success, length = run_episodes(agent, envs, 4, np.array([7, 8]), seed=11, temperature=0.25)
    assert length.dtype == np.int64 and list(length) == [3, 3]
    for env, episode in zip(envs, (7, 8)):
        s = episode_seed(11, 4, episode)
        assert env.log == [('action_space.seed', s), ('reset', s, {'task_id': 4})]
    call = agent.calls[0]
    assert call['observations'].dtype == np.float32 and call['goals'].dtype == np.float32
    expected_goals = np.float32([[episode_seed(11, 4, 7), -1], [episode_seed(11, 4, 8), -1]])
    np.testing.assert_array_equal(call['goals'], expected_goals)
    assert {c['temperature'] for c in agent.calls} == {0.25} and len(agent.calls) == 3
    key = jax.random.PRNGKey(episode_seed(11, 4, 7))  # a wave's keys come from its first episode
    for t, c in enumerate(agent.calls):
        np.testing.assert_array_equal(c['seed'], jax.random.fold_in(key, t))


def test_evaluate_runs_every_episode_id_once_in_waves():
    from utils.evaluation import episode_seed
    envs = [RecordingEnv(limit=2), RecordingEnv(limit=2)]
    evaluate(RecordingAgent(), envs, 1, num_episodes=5, seed=3)
    seeds = [entry[1] for env in envs for entry in env.log if entry[0] == 'reset']
    assert sorted(seeds) == sorted(episode_seed(3, 1, e) for e in range(5))


def test_evaluate_passes_temperature_noise_and_recording_on():
    agent, trajectories = RecordingAgent(0.9), []
    env = RecordingEnv(limit=2)
    evaluate(agent, [env], 2, num_episodes=1, seed=5, temperature=0.5, eval_gaussian=0.3, trajectories=trajectories)
    assert {c['temperature'] for c in agent.calls} == {0.5}
    noise = np.random.default_rng([5, 2, 0]).normal(0, 0.3, (2, 1, 2))  # one draw per step for the wave
    np.testing.assert_allclose(np.stack(env.actions), np.clip(0.9 + noise[:, 0], -1, 1), rtol=1e-6)
    assert (np.stack(env.actions) <= 1).all() and len(trajectories) == 1
    assert trajectories[0]['length'] == 2 and trajectories[0]['observations'].shape == (3, 2)


def test_teleport_mazes_draw_from_each_episodes_own_rng():
    """An episode sees the same global-RNG draws alone or beside another, and the caller's RNG is untouched."""
    np.random.seed(0)
    before = np.random.get_state()[1].copy()
    alone = RecordingEnv(limit=4, teleport=True)
    run_episodes(RecordingAgent(), [alone], 1, np.array([1]), seed=0, temperature=0.0)
    pair = [RecordingEnv(limit=4, teleport=True), RecordingEnv(limit=4, teleport=True)]
    run_episodes(RecordingAgent(), pair, 1, np.array([1, 2]), seed=0, temperature=0.0)
    assert alone.draws == pair[0].draws and pair[0].draws != pair[1].draws
    np.testing.assert_array_equal(np.random.get_state()[1], before)


class GoalFrameEnv(RecordingEnv):
    """Returns a goal frame at reset when asked to render it (OGBench's ``render_goal``)."""

    def reset(self, seed=None, options=None):
        ob, info = super().reset(seed, options)
        if options.get('render_goal'):
            info['goal_rendered'] = f'goal frame of {seed}'
        return ob, info


class LogRecorder:
    """A stand-in for utils.videos.Recorder that logs how the evaluation calls it."""

    def __init__(self):
        self.log = []

    def begin(self, i, goal_frame):
        self.log.append(('begin', i, goal_frame))

    def subgoals(self, agent, observations, goals, key, temperature):
        self.log.append(('subgoals', agent, observations.copy(), goals.copy(), np.asarray(key), temperature))
        return f'subgoals of step {sum(e[0] == "subgoals" for e in self.log) - 1}'

    def after_step(self, i, env, length, done, subgoals):
        self.log.append(('after_step', i, env, int(length), done, subgoals))


def test_a_recorded_wave_asks_for_the_goal_frame_and_reports_every_step():
    import jax
    from utils.evaluation import episode_seed
    envs, agent, recorder = [GoalFrameEnv(limit=2), GoalFrameEnv(limit=3)], RecordingAgent(), LogRecorder()
    run_episodes(agent, envs, 2, np.array([0, 1]), seed=4, temperature=0.5, recorder=recorder)
    s0, s1 = episode_seed(4, 2, 0), episode_seed(4, 2, 1)
    assert envs[0].log[1] == ('reset', s0, {'task_id': 2, 'render_goal': True})
    assert recorder.log[:2] == [('begin', 0, f'goal frame of {s0}'), ('begin', 1, f'goal frame of {s1}')]
    steps = [e for e in recorder.log if e[0] == 'after_step']
    assert [(i, env is envs[i], length, done, marks) for _, i, env, length, done, marks in steps] == [
        (0, True, 1, False, 'subgoals of step 0'), (1, True, 1, False, 'subgoals of step 0'),
        (0, True, 2, True, 'subgoals of step 1'), (1, True, 2, False, 'subgoals of step 1'),
        (1, True, 3, True, 'subgoals of step 2')]
    asked = [e for e in recorder.log if e[0] == 'subgoals']
    assert all(e[1] is agent and e[5] == 0.5 for e in asked)
    np.testing.assert_array_equal(asked[0][3], np.float32([[s0, -1], [s1, -1]]))
    np.testing.assert_array_equal(asked[1][2], np.float32([[1, 1], [1, 1]]))  # the observations after step 1
    np.testing.assert_array_equal(asked[0][4], jax.random.fold_in(jax.random.PRNGKey(s0), 0))
    plain = GoalFrameEnv(limit=2)
    run_episodes(agent, [plain], 2, np.array([0]), seed=4, temperature=0.5)
    assert plain.log[1] == ('reset', s0, {'task_id': 2})  # unrecorded: OGBench's plain reset


def test_the_agent_sees_each_steps_new_observations_and_the_env_gets_the_actions():
    agent, env = RecordingAgent(0.25), RecordingEnv(limit=3, teleport=True)
    run_episodes(agent, [env], 1, np.array([0]), seed=0, temperature=0.0)
    np.testing.assert_array_equal([c['observations'][0, 0] for c in agent.calls[1:]], [1, 2])  # ScriptedEnv's t
    np.testing.assert_array_equal(np.stack(env.actions), np.full((3, 2), 0.25, np.float32))


def test_action_noise_is_clipped_on_both_sides():
    for value in (0.9, -0.9):
        env = RecordingEnv(limit=50)
        evaluate(RecordingAgent(value), [env], 1, num_episodes=1, seed=2, eval_gaussian=3.0)
        actions = np.stack(env.actions)
        assert actions.min() == -1 and actions.max() == 1 and len(np.unique(actions)) > 10


def test_evaluate_defaults_and_all_tasks_pass_temperature_and_noise_through():
    from utils.evaluation import evaluate_all_tasks
    agent = RecordingAgent()
    evaluate(agent, [RecordingEnv(limit=1)], 1, num_episodes=1)
    assert agent.calls[0]['temperature'] == 0.0  # OGBench's evaluation temperature
    plain = RecordingEnv(limit=1)
    evaluate(RecordingAgent(), [plain], 1, num_episodes=1, seed=0)
    default = RecordingEnv(limit=1)
    evaluate(RecordingAgent(), [default], 1, num_episodes=1)
    assert default.log == plain.log  # seed 0 by default
    agent, env = RecordingAgent(0.0), TwoTaskEnv()
    env.actions, env.log = [], []
    env.step = lambda action, step=env.step: (env.actions.append(np.array(action)), step(action))[1]
    evaluate_all_tasks(agent, [env], num_episodes=1, seed=1, temperature=0.7, eval_gaussian=0.5)
    assert {c['temperature'] for c in agent.calls} == {0.7} and np.abs(np.stack(env.actions)).max() > 0
    agent = RecordingAgent()
    evaluate_all_tasks(agent, [TwoTaskEnv()], num_episodes=1)
    assert {c['temperature'] for c in agent.calls} == {0.0}


def test_recorded_trajectories_hold_each_episodes_fields():
    trajectories = []
    run_episodes(Still(), [ScriptedEnv(limit=3, goal_at=2), ScriptedEnv(limit=3)], 1, np.array([5, 6]), seed=0,
                 temperature=0.0, trajectories=trajectories)
    assert [(t['episode'], t['success'], t['length']) for t in trajectories] == [(5, 1.0, 2), (6, 0.0, 3)]
    assert isinstance(trajectories[0]['success'], float) and isinstance(trajectories[0]['episode'], int)
    np.testing.assert_array_equal(trajectories[1]['observations'][:, 0], [0, 1, 2, 3])
    np.testing.assert_array_equal(trajectories[0]['goal'], [1, 1])


class TwoTaskRecordingEnv(TwoTaskEnv):
    def __init__(self):
        super().__init__()
        self.seeds = []

    def reset(self, seed=None, options=None):
        self.seeds.append(seed)
        return super().reset(seed, options)


def test_all_tasks_are_evaluated_with_seed_zero_by_default():
    from utils.evaluation import evaluate_all_tasks
    default, zero = TwoTaskRecordingEnv(), TwoTaskRecordingEnv()
    evaluate_all_tasks(Still(), [default], num_episodes=2)
    evaluate_all_tasks(Still(), [zero], num_episodes=2, seed=0)
    assert default.seeds == zero.seeds and len(set(default.seeds)) == 4
