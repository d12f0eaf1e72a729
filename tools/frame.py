"""Every run directory as rows of one tidy pandas DataFrame, then a row per run and a row per group of seeds.

:func:`load_frame`: a row per run and logged step (evaluation or training log), with the run's task, agent, preset,
data sizes, ``setting`` (the config entries that differ from the agent's defaults after its preset: an entry
added later joins the older runs at its default, with no list to edit), seed, success (overall and per task) and
DreamHIQL's mechanism metrics from ``train.csv``. :func:`score_runs` scores each finished run as OGBench does (the
mean of its last three evaluations after step 1, else its final one); :func:`group_runs` gathers the seeds of a
setting.
"""

import math
import sys

import numpy as np
import pandas as pd

from tools.runs import OVERALL, load_run, read_train_log

MECHANISM = ('training/novelty/r_high', 'training/novelty/r_low', 'training/low_actor/explore_share',
             'training/low_actor/adv_exploit', 'training/low_actor/adv_mix', 'training/low_actor/v_exploit_mean',
             'training/low_actor/v_explore_mean', 'training/low_actor/in_warmup')
# what the low-level policy receives against HIQL's advantage (logged by runs made since these were added)
RECEIVED = ('training/low_actor/adv_corr', 'training/low_actor/sign_flip', 'training/low_actor/cross_var_share')
KEYS = ['task', 'agent', 'preset', 'train_steps', 'eval_episodes', 'high', 'low_dataset', 'low', 'all_low', 'ratio',
        'setting']


def agent_defaults():
    """{agent_name: its get_config() as a dict}, from the registered agents."""
    from agents import agents
    return {name: sys.modules[cls.__module__].get_config().to_dict() for name, cls in agents.items()}


def _plain(value):
    return tuple(_plain(v) for v in value) if isinstance(value, (list, tuple)) else value


def changed_entries(run, defaults):
    """{entry: value} of the run's config away from its agent's defaults after its preset; a warm-up of one pass
    over D_high is the default (``warmup_steps=None`` means one pass)."""
    base = dict(defaults.get(run.agent.get('agent_name'), {}))
    base.update({k[6:]: v for k, v in run.meta.get('preset_changes', {}).items() if k.startswith('agent.')})
    one_pass = math.ceil(run.data.get('train_transitions', 0) / run.agent.get('batch_size', 1))
    changed = {}
    for key, value in run.agent.items():
        value = None if key == 'warmup_steps' and value == one_pass else _plain(value)
        if key != 'agent_name' and value != _plain(base.get(key, '<absent>')):
            changed[key] = value
    return changed


def describe(value):
    """Compact text of a config value for labels (tuples as 256x256)."""
    return 'x'.join(map(str, value)) if isinstance(value, tuple) else str(value)


def run_row(run, defaults):
    """The columns every row of one run shares."""
    flags, low = run.flags, run.data.get('suboptimal_path')
    changed = changed_entries(run, defaults) if run.agent else {}
    merged = '_merged' if run.data.get('mode') == 'merged' else ''
    requested, ratio = flags.get('suboptimal_transitions'), flags.get('suboptimal_ratio')
    return dict(path=run.path, root=run.path.split('/')[-2] if '/' in run.path else '', status=run.status,
                reason=run.reason, task=flags.get('env_name'), agent=run.agent.get('agent_name', '?') + merged,
                preset=flags.get('preset', 'none'), seed=flags.get('seed'), train_steps=flags.get('train_steps'),
                eval_episodes=flags.get('eval_episodes'), high=run.data.get('train_transitions'),
                low_dataset=low.split('/')[-1] if low else '',
                low=requested or (run.data.get('suboptimal_available_transitions') if low and ratio is None else 0),
                ratio=ratio or 0.0, all_low=not requested and not ratio, changed=changed,
                setting=', '.join(f'{k}={describe(v)}' for k, v in sorted(changed.items())))


def load_frame(run_dirs, seeds=None):
    """A row per run and logged step (one row without a step for a run that did not finish); ``seeds``: keep
    those (and broken runs)."""
    defaults, parts = agent_defaults(), []
    for run in map(load_run, run_dirs):
        common = run_row(run, defaults)
        if run.status != 'finished':
            parts.append(pd.DataFrame([common]))
            continue
        evals = pd.DataFrame(run.evals).rename(columns={OVERALL: 'success'})
        evals = evals[['step', 'success'] + [c for c in evals if c.startswith('evaluation/task') and
                                             c.endswith('_success')]]
        train = pd.DataFrame([dict(step=s, **{c: row.get(c) for c in MECHANISM + RECEIVED})
                              for s, row in read_train_log(run.path).items()], columns=['step', *MECHANISM, *RECEIVED])
        rows = evals.merge(train.apply(pd.to_numeric, errors='coerce'), on='step', how='outer')
        parts.append(rows.assign(**{k: [v] * len(rows) for k, v in common.items()}))
    frame = pd.concat(parts, ignore_index=True)
    if seeds is not None:
        frame = frame[(frame.status == 'broken') | frame.seed.isin(seeds)]
    return frame.reset_index(drop=True)


def run_score(evals, episodes):
    """(score, rule, evaluation s.e.) of one run's evaluation rows: the last three after step 1 when three, else
    the final one; the s.e. from the episodes alone (tasks weigh equally, each binomial; None without them)."""
    trained = evals[evals.step > 1]
    rows, rule = (trained.iloc[-3:], 'last3') if len(trained) >= 3 else (evals.iloc[-1:], 'final')
    tasks = rows[[c for c in rows if c.startswith('evaluation/task')]]
    se = None
    if episodes and tasks.shape[1] and not tasks.isna().any().any():
        variances = (tasks * (1 - tasks) / episodes).sum(axis=1) / tasks.shape[1] ** 2
        se = math.sqrt(variances.sum()) / len(rows)
    return float(rows.success.mean()), rule, se


def score_runs(frame):
    """A row per finished run: its keys, seed, score, rule and evaluation s.e."""
    rows = []
    for path, run in frame[frame.status == 'finished'].groupby('path', sort=True):
        evals = run.dropna(subset=['success']).sort_values('step')
        score, rule, se = run_score(evals, run.eval_episodes.iloc[0])
        rows.append(dict(run.iloc[0][['path', 'root', 'seed', 'changed', *KEYS]], score=score, rule=rule, se=se))
    return pd.DataFrame(rows, columns=['path', 'root', 'seed', 'changed', *KEYS, 'score', 'rule', 'se'])


def group_runs(runs):
    """A row per (task, agent, setting) with the seeds in order (a repeated seed: the first run by path kept, the
    others in ``dropped``), their scores, n, mean, std (ddof=0)."""
    out = []
    for _, rows in runs.groupby(KEYS, sort=False, dropna=False):
        repeated = rows.seed.duplicated()
        kept = rows[~repeated].sort_values('seed', kind='stable')
        scores = tuple(kept.score)
        out.append(dict(kept.iloc[0][['changed', *KEYS]], seeds=tuple(kept.seed), scores=scores, paths=tuple(kept.path),
                        rules=tuple(kept.rule), ses=tuple(kept.se), dropped=tuple(rows[repeated].path), n=len(scores),
                        mean=float(np.mean(scores)), std=float(np.std(scores))))
    return pd.DataFrame(out)
