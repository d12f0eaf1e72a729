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
