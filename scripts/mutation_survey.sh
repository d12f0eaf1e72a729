#!/usr/bin/env bash
# The mutation survey (docs/mutation.md): mutmut mutates the files setup.cfg's [mutmut] names, one change at a
# time, and runs the listed fast tests that reach each mutated function; then the tally and every survivor.
#   pip install -r requirements-dev.txt            # mutmut
#   bash scripts/mutation_survey.sh                 # everything (hours on 2 cores: the agents' tests compile)
#   bash scripts/mutation_survey.sh 'utils.losses*' 'agents.hiql.xǁHIQLAgentǁvalue_loss*'   # some mutants
# Results stay in mutants/ (git-ignored), so a stopped survey run with no names continues where it was; a changed
# test file or source function re-tests only the mutants it can affect. Named mutants (or a pattern) are all
# rerun, scored or not, so to finish part of a stopped survey name only what is left:
#   bash scripts/mutation_survey.sh $(.venv/bin/python scripts/mutation_survivors.py --unscored 'agents.*')
# CHILDREN=N runs N mutants at a time (default 1).
set -euo pipefail
cd "$(dirname "$0")/.."
MUTMUT=${MUTMUT:-.venv/bin/mutmut}
PYTHON=${PYTHON:-.venv/bin/python}
"$MUTMUT" run --max-children "${CHILDREN:-1}" "$@" | tr '\r' '\n' | grep -v '^\s*$' | tail -n 3
"$PYTHON" scripts/mutation_survivors.py
