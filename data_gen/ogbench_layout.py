"""OGBench's own expert directories (``data_gen_scripts/main_sac.py``), read as this project's experts.

OGBench writes two kinds of files into an expert directory (e.g. its released ``experts/ant``, step 400000,
and ``experts/humanoid``, step 40000000):

* ``flags.json``: every absl flag of ``main_sac.py`` at the *top level* (``env_name``, ``seed``,
  ``train_steps``, ``save_dir``, ...) and the SAC config under ``agent`` (``ConfigDict.to_dict()``;
  ``target_entropy`` is null there, since ``create`` fills it in only after the file is written).
  This project's ``data_gen/train_expert.py`` writes ``{agent, dims, flags}`` instead, with the flags
  one level down.
* ``params_<step>.pkl``: a pickle of ``{'agent': flax.serialization.to_state_dict(agent)}``, whose tree
  (``rng``; ``network`` with ``step``, ``params`` and ``opt_state``; the modules ``modules_critic``,
  ``modules_target_critic``, ``modules_actor``, ``modules_alpha`` and their layers) is exactly the one of
  this project's ``agents/sac.py``. The parameters therefore need no renaming: only ``flags.json`` is
  mapped (:func:`project_flags`), and the pickle is restored as it is (its ``jax.Array`` leaves, of any JAX
  release, as numpy arrays: ``utils.flax_utils.restore_agent``).

The functions here raise :class:`utils.flax_utils.CheckpointError` with one-line messages that name the file.
"""

from utils.flax_utils import CheckpointError

# SAC settings OGBench's sac.py fixes in code rather than in its config, so its flags.json lacks them: the
# actor's log-std clip [-5, 2] and the entropy term in the critic target. Spelled out so that a change of
# this project's defaults cannot change how an OGBench expert acts.
OGBENCH_FIXED_SAC = dict(log_std_min=-5.0, log_std_max=2.0, backup_entropy=True)


def layout_of(flags, path):
    """``'project'`` (``train_expert.py``: ``flags`` and ``agent``) or ``'ogbench'`` (``main_sac.py``:
    ``env_name`` and ``agent`` at the top level) for a parsed ``flags.json`` read from ``path``."""
    if isinstance(flags, dict) and isinstance(flags.get('agent'), dict):
        if isinstance(flags.get('flags'), dict) and 'env_name' in flags['flags']:
            return 'project'
        if 'flags' not in flags and isinstance(flags.get('env_name'), str):
            return 'ogbench'
    found = sorted(flags) if isinstance(flags, dict) else type(flags).__name__
    raise CheckpointError(f'{path} is not an expert flags.json: expected data_gen/train_expert.py\'s keys (agent, '
                          f'flags with env_name, dims) or OGBench main_sac.py\'s (agent and env_name at the top '
                          f'level); found {found}.')


def sac_overrides(agent, path):
    """OGBench's agent config as overrides of this project's SAC config (its fixed settings added)."""
    if agent.get('agent_name', 'sac') != 'sac':
        raise CheckpointError(f"{path} describes an OGBench {agent['agent_name']!r} run, not a SAC expert.")
    return {**OGBENCH_FIXED_SAC, **agent}  # keys this SAC does not know are refused by expert_utils.sac_config


def project_flags(flags, path, body_dims):
    """OGBench's ``flags.json`` in this project's layout: ``{agent, dims, flags}``.

    ``body_dims`` maps an online task to its (expert input dim, action dim); OGBench records no dims, so they
    come from the task, which must be one of them.
    """
    env_name = flags['env_name']
    if env_name not in body_dims:
        raise CheckpointError(f'{path} is an expert for {env_name!r}; a maze expert is trained on one of '
                              f'{sorted(body_dims)}.')
    obs_dim, act_dim = body_dims[env_name]
    return dict(agent=sac_overrides(flags['agent'], path), dims=dict(obs_dim=obs_dim, act_dim=act_dim),
                flags={k: v for k, v in flags.items() if k != 'agent'})
