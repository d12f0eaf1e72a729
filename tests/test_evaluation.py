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
