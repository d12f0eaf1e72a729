"""What every entry point's flags may be: one :class:`utils.validation.Rule` table per script.

Each script checks its flags against its table before any work starts (``utils.validation``), the
property test (``tests/test_flag_rules.py``) draws values against the same tables, and the
"Flag values" section of ``docs/errors.md`` is generated from them (``python -m utils.flag_rules
--write`` rewrites it, ``--check`` says whether it is current), so the three cannot drift.

Names are checked against what exists (environment ids, agents, tables, scales), numbers against
their ranges, paths against what they must be. Checks that need the data (a dataset's size, its
dimensions) stay where the data is read and give one line too.
"""

import functools
import os
import sys

from utils.validation import (Rule, UserError, absl_values, check_flags, existing_dir, integer_at_least, is_integer,
                              list_of, name_part, number_in, one_of, positive_int, seed_rule, writable_dir,
                              writable_file)

ENV_FIX = 'e.g. pointmaze-medium-navigate-v0 (OGBench naming: <body>-<maze>-<type>-v0)'


@functools.lru_cache(maxsize=1)
def _env_ids():
    import gymnasium
    import ogbench  # noqa: F401  (registers OGBench's environment ids)

    return frozenset(gymnasium.envs.registry)


def registered_dataset_name():
    """A dataset name whose environment id is registered (``pointmaze-medium-navigate-v0`` -> ``pointmaze-medium-v0``)."""
    from envs.env_utils import env_name_from_dataset

    return Rule(lambda v: isinstance(v, str) and env_name_from_dataset(v) in _env_ids(),
                'a dataset name of a registered environment', ENV_FIX)


MAZE_BODIES = ('pointmaze', 'antmaze', 'humanoidmaze')  # the bodies with an oracle policy for collection


def maze_env_id():
    """A registered maze environment id, the only kind the collection's oracle can steer."""
    return Rule(lambda v: isinstance(v, str) and v.split('-')[0] in MAZE_BODIES and v in _env_ids(),
                f"a registered {', '.join(MAZE_BODIES)} environment id", 'e.g. pointmaze-medium-v0 or antmaze-large-v0')


HIDDEN_DIMS = Rule(lambda v: len(v) > 0 and all(is_integer(x) and x > 0 for x in v),
                   'a non-empty tuple of integers > 0', 'e.g. --agent.value_hidden_dims="(256, 256)"')
PROBABILITY = number_in(0, 1)
# Each environment instance holds its own MuJoCo model and data; beyond a few hundred, lockstep
# evaluation gains nothing and the instances can exhaust host memory.
ENV_INSTANCES = positive_int(high=512, fix='50 (the default) fills the batched policy call')

# main.py: run flags (checked in this order; the first failure is reported).
MAIN = dict(
    train_steps=positive_int(), log_interval=positive_int(), eval_interval=positive_int(),
    save_interval=positive_int(), eval_episodes=positive_int(), eval_num_envs=ENV_INSTANCES,
    num_seeds=positive_int(),
    eval_tasks=integer_at_least(1, high=5, optional=True, fix='every OGBench maze has 5 evaluation tasks'),
    seed=seed_rule(), suboptimal_seed=seed_rule(),
    env_name=registered_dataset_name(),
    save_dir=writable_dir(), run_group=name_part(), run_name=name_part(optional=True),
    restore_path=existing_dir(optional=True, fix='a run directory that holds params_<step>.msgpack'),
    restore_epoch=integer_at_least(0, optional=True),
    dataset_dir=Rule(lambda v: v != '' and not os.path.isfile(os.path.expanduser(v)), 'a directory (not a file)'),
    eval_temperature=number_in(0), eval_gaussian=number_in(0, optional=True), video_episodes=integer_at_least(0),
    suboptimal_transitions=positive_int(optional=True), suboptimal_ratio=number_in(0, low_open=True, optional=True),
)

# main.py: agent config entries, as --agent.KEY (an entry an agent does not have is skipped).
AGENT = dict(
    batch_size=positive_int(), lr=number_in(0, low_open=True), discount=number_in(0, 1, low_open=True),
    subgoal_steps=positive_int(), expectile=number_in(0, 1, low_open=True, high_open=True),
    tau=number_in(0, 1, low_open=True), alpha=number_in(0), high_alpha=number_in(0), low_alpha=number_in(0),
    rep_dim=positive_int(), latent_dim=positive_int(), dim_per_component=positive_int(),
    eps=number_in(0, low_open=True), p_aug=PROBABILITY,
    value_p_curgoal=PROBABILITY, value_p_trajgoal=PROBABILITY, value_p_randomgoal=PROBABILITY,
    actor_p_curgoal=PROBABILITY, actor_p_trajgoal=PROBABILITY, actor_p_randomgoal=PROBABILITY,
    actor_hidden_dims=HIDDEN_DIMS, value_hidden_dims=HIDDEN_DIMS, novelty_hidden_dims=HIDDEN_DIMS,
    a_minus=PROBABILITY, a_plus=PROBABILITY, novelty_constant=PROBABILITY,
    suboptimal_batch_size=positive_int(optional=True), warmup_steps=integer_at_least(0, optional=True),
    dataset_class=one_of(('GCDataset', 'HGCDataset')),
)

def check_run_flags(flags):
    """main.py's run flags: each against its rule (``utils.flag_rules.MAIN``), then the combinations."""
    check_flags(absl_values(flags, MAIN), MAIN)
    if flags.resume and flags.overwrite:
        raise UserError('--resume continues a run and --overwrite restarts it: pass only one.')
    if flags.num_seeds > 1 and flags.sampler == 'host':
        raise UserError('--num_seeds > 1 needs --sampler=device.')
    if flags.restore_path is not None and flags.restore_epoch is None:
        raise UserError(f'--restore_path={flags.restore_path} needs --restore_epoch=STEP, the step of the '
                        'params_<STEP>.msgpack to restore.')


def check_agent_config(config, registry, agent_file):
    """The agent is registered, its entries are in range (``utils.flag_rules.AGENT``), and the agent's own
    ``check_config`` (if it has one) accepts the config; returns the agent class."""
    if config.get('agent_name') not in registry:
        raise UserError(f"Agent config {agent_file} names agent_name={config.get('agent_name')!r}, "
                        f'which is not registered in agents/__init__.py ({sorted(registry)}).')
    check_flags({k: config[k] for k in AGENT if k in config}, AGENT, prefix='--agent.')
    agent_class = registry[config.agent_name]
    if hasattr(agent_class, 'check_config'):
        try:
            agent_class.check_config(config)
        except ValueError as e:
            raise UserError(str(e)) from None
    return agent_class


GENERATE = dict(
    env_name=maze_env_id(), dataset_type=one_of(('navigate', 'stitch', 'explore', 'path')),
    save_path=writable_file(fix='e.g. --save_path=~/.ogbench/data/pointmaze-medium-navigate-v0.npz'),
    restore_path=existing_dir(optional=True, fix='the expert directory, e.g. experts/ant'),
    restore_epoch=integer_at_least(0, optional=True), noise=number_in(0), num_episodes=positive_int(),
    max_episode_steps=integer_at_least(2), seed=seed_rule(), checkpoint_every=integer_at_least(0),
)


def _online_envs():
    from envs.env_utils import ONLINE_ENVS

    return sorted(ONLINE_ENVS)


TRAIN_EXPERT = dict(
    env_name=Rule(lambda v: v in _online_envs(), 'an online expert task', 'online-ant-xy-v0 or online-humanoid-xy-v0'),
    save_dir=writable_dir(), seed=seed_rule(), train_steps=positive_int(), max_episode_steps=positive_int(),
    train_interval=positive_int(), start_training=integer_at_least(0),
    buffer_size=positive_int(high=20_000_000, fix='the replay buffer is allocated up front (a 20M-transition humanoid '
                             'buffer is about 13 GB)'),
    log_interval=positive_int(), eval_interval=positive_int(), eval_episodes=positive_int(),
    save_interval=positive_int(), checkpoint_interval=positive_int(), fall_height=number_in(0),
)

REPORT = dict(
    dataset_paths=Rule(lambda v: 1 <= len(v) <= 2 and all(os.path.isfile(os.path.expanduser(p)) for p in v),
                       'one or two existing .npz files, comma-separated'),
    figure_path=writable_file(optional=True),
)

PLOT_MAPS = dict(
    run_dir=existing_dir(fix='a main.py run directory (holds flags.json)'), step=integer_at_least(0, optional=True),
    task_id=integer_at_least(1, high=5), out_dir=writable_dir(optional=True), grid_per_cell=integer_at_least(1, high=64),
    eval_episodes=positive_int(optional=True),
)

BENCH = dict(
    scales=list_of(('cpu', 'paper', 'tiny')), agents=list_of(('hiql', 'dream_hiql')), steps=integer_at_least(2),
    eval_episodes=positive_int(), eval_envs=ENV_INSTANCES, num_seeds=positive_int(), obs_dim=integer_at_least(2),
    matmul_size=integer_at_least(16, high=32768), csv_path=writable_file(optional=True),
)

DEVICE_CHECK = dict(
    out_dir=writable_dir(), work_dir=writable_dir(), data_dir=writable_dir(optional=True),
    num_seeds=positive_int(optional=True), episodes=integer_at_least(2, optional=True),
    bench_steps=integer_at_least(10, optional=True), train_budget_s=number_in(0, low_open=True),
    deadline_s=number_in(0, low_open=True), overhead_s=number_in(0), max_train_steps=positive_int(),
    eval_episodes=positive_int(), agents=list_of(('hiql', 'dream_hiql')),
)


AGGREGATE_ROOTS = dict(  # the positional arguments
    roots=Rule(lambda v: len(v) > 0 and all(os.path.isdir(p) for p in v), 'existing directories',
               'directories that hold run directories, e.g. results/cpu/runs/table1_cpu'),
)
AGGREGATE = dict(
    out_dir=writable_dir(), reps=integer_at_least(100, fix='the default is 10000'), bootstrap_seed=seed_rule(),
)

SWEEP = dict(
    workers=positive_int(), save_dir=writable_dir(), ray_cpus_per_cell=number_in(0, low_open=True),
    ray_gpus_per_cell=number_in(0), ray_local_cpus=positive_int(optional=True), active_grace_s=number_in(0),
)

# Flags without a rule above, and why: booleans and enums are checked by the flag parser itself; the
# others are checked where their value is used, with a one-line error of their own.
UNRULED = {
    'main.py': dict(
        dataset_path='read by the dataset loader: a missing or malformed file names the command that makes it',
        suboptimal_dataset_name='read by the dataset loader (same errors as --env_name\'s file)',
        suboptimal_dataset_path='read by the dataset loader (same errors as --dataset_path)',
        preset='utils.presets: "Unknown --preset=...; choose one of ..."'),
    'data_gen/report.py': dict(dataset_names='names parsed by the report: a name of no maze is one error line'),
    'bench/device_check.py': dict(commit='free text, only written into the report'),
    'tools/aggregate.py': dict(
        table='parse_tables: "unknown --table ...; choose from ..."', groups_csv='a file name inside --out_dir',
        seeds='parse_seeds: "--seeds must be comma-separated integers ..."'),
    'tools/sweep.py': dict(
        experiment='free text: the run group name', cell='parse_cell: one error line naming the bad cell',
        paper_tasks='normalize_task: an unknown task is one error line', cpu_tasks='as --paper_tasks',
        tasks='as --paper_tasks', variants='select_variants: an unknown name is one error line listing the known ones',
        seeds='"seeds" must be integers: one error line', shard='parse_shard: "SHARD must be i/n ..."',
        ray_address='Ray reports a bad address; a missing Ray is one error line', python='the interpreter to run',
        extra_args='passed to main.py, which checks them', dry_run_cmd='tests only'),
}

# entry point -> (how to run it, its table(s) as (flag prefix, rules))
ENTRY_POINTS = {
    'main.py': ('python main.py', (('--', MAIN), ('--agent.', AGENT))),
    'data_gen/generate_locomaze.py': ('python data_gen/generate_locomaze.py', (('--', GENERATE),)),
    'data_gen/train_expert.py': ('python data_gen/train_expert.py', (('--', TRAIN_EXPERT),)),
    'data_gen/report.py': ('python data_gen/report.py', (('--', REPORT),)),
    'tools/plot_maps.py': ('python -m tools.plot_maps', (('--', PLOT_MAPS),)),
    'bench/bench.py': ('python bench/bench.py', (('--', BENCH),)),
    'bench/device_check.py': ('bash scripts/device_check.sh', (('--', DEVICE_CHECK),)),
    'tools/aggregate.py': ('python -m tools.aggregate', (('', AGGREGATE_ROOTS), ('--', AGGREGATE))),
    'tools/sweep.py': ('python -m tools.sweep', (('--', SWEEP),)),
}


# --- docs/errors.md's generated section ----------------------------------------------------------

DOC_PATH = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), 'docs', 'errors.md')
BEGIN, END = '<!-- flag rules: generated by python -m utils.flag_rules --write -->', '<!-- end of flag rules -->'


def markdown():
    """The "Flag values" tables: every checked flag of every entry point and what it must be."""
    out = [BEGIN, '', '### Flag values', '',
           'Every entry point checks these before any work starts. A value outside them stops it with one line,',
           '`error: --FLAG must be ALLOWED (got VALUE); FIX.`, and exit code 2; a flag of the wrong type or an',
           'unknown flag stops it the same way (`error: ... (see --help).`). Optional flags also accept their',
           'unset default.', '']
    for script, (command, tables) in ENTRY_POINTS.items():
        out += [f'`{command}` ({script}):', '', '| flag | must be |', '| --- | --- |']
        for prefix, rules in tables:
            for name, rule in rules.items():
                allowed = rule.allowed + (f' ({rule.fix})' if rule.fix else '') + (', or unset' if rule.optional else '')
                out.append(f'| `{prefix}{name}` | {allowed} |')
        out.append('')
    out.append(END)
    return '\n'.join(out)


def current_doc():
    text = open(DOC_PATH).read()
    if BEGIN not in text or END not in text:
        return text, None
    start, end = text.index(BEGIN), text.index(END) + len(END)
    return text, text[start:end]


def main(argv):
    text, block = current_doc()
    if '--check' in argv:
        if block != markdown():
            print(f'{DOC_PATH}: the flag rules section is out of date; run python -m utils.flag_rules --write',
                  file=sys.stderr)
            return 1
        print(f'{DOC_PATH}: flag rules section is up to date')
        return 0
    if '--write' in argv:
        new = text.replace(block, markdown()) if block is not None else text.rstrip() + '\n\n' + markdown() + '\n'
        with open(DOC_PATH, 'w') as f:
            f.write(new)
        return 0
    print(markdown())
    return 0


if __name__ == '__main__':
    sys.exit(main(sys.argv[1:]))
