"""docs/architecture.md's layer rule, read from the imports themselves (function-level ones included):
envs/ imports nothing of the project, utils/ neither data_gen/ nor tools/, agents/ only utils/, main.py
nothing from tools/, and utils/files.py (atomic writes, checksums) only the standard library."""

import ast
import glob
import os
import sys

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PROJECT = ('agents', 'data_gen', 'didactic', 'envs', 'tools', 'utils', 'bench', 'main')


def imported_packages(path):
    """The top-level package of every module ``path`` imports (relative imports as their package)."""
    tree = ast.parse(open(path).read(), path)
    names = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names.update(alias.name.split('.')[0] for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            names.add(node.module.split('.')[0] if node.module and not node.level else '.')
    return names


@pytest.mark.parametrize('layer,forbidden', [('utils', {'data_gen', 'tools'}),
                                             ('agents', set(PROJECT) - {'agents', 'utils'}),
                                             ('envs', set(PROJECT) - {'envs'}), ('main.py', {'tools'})])
def test_a_layer_imports_only_layers_below_it(layer, forbidden):
    files = [os.path.join(ROOT, layer)] if layer.endswith('.py') else glob.glob(os.path.join(ROOT, layer, '*.py'))
    assert files
    found = {os.path.relpath(f, ROOT): sorted(imported_packages(f) & forbidden) for f in files}
    assert {f: names for f, names in found.items() if names} == {}


def test_the_import_reader_sees_imports_inside_functions(tmp_path):
    path = tmp_path / 'm.py'
    path.write_text('import os\n\ndef f():\n    from data_gen.online_envs import X\n')
    assert imported_packages(str(path)) == {'os', 'data_gen'}


def test_the_file_writer_needs_only_the_standard_library():
    """Checkpoints, logs, datasets and the results tools all write through utils/files.py: importing it must
    not pull in flax or JAX (a results tool or a data script reading it stays light)."""
    names = imported_packages(os.path.join(ROOT, 'utils', 'files.py'))
    assert names and names <= set(sys.stdlib_module_names), sorted(names - set(sys.stdlib_module_names))


def test_every_writer_uses_the_one_atomic_rename():
    """No second copy of the temporary-file-and-rename: os.replace appears in utils/files.py alone."""
    files = [f for layer in PROJECT for f in (glob.glob(os.path.join(ROOT, layer, '**', '*.py'), recursive=True)
                                              or glob.glob(os.path.join(ROOT, f'{layer}.py')))]
    assert len(files) > 30
    renaming = {os.path.relpath(f, ROOT) for f in files if 'os.replace' in open(f).read()}
    assert renaming == {os.path.join('utils', 'files.py')}


def test_pickle_is_opened_in_one_place_only():
    """The project's own files are msgpack, JSON, CSV or npz; a pickle is opened only for a user's OGBench file,
    behind --allow_pickle (utils/flax_utils.py: _unpickle)."""
    files = [f for layer in PROJECT for f in (glob.glob(os.path.join(ROOT, layer, '**', '*.py'), recursive=True)
                                              or glob.glob(os.path.join(ROOT, f'{layer}.py')))]
    opening = {os.path.relpath(f, ROOT) for f in files if any(call in open(f).read()
                                                               for call in ('pickle.load', 'pickle.Unpickler'))}
    assert opening == {os.path.join('utils', 'flax_utils.py')}


def imported_modules(path):
    """Every module ``path`` imports, dotted in full (``from utils import flag_rules`` as ``utils.flag_rules``)."""
    names = set()
    for node in ast.walk(ast.parse(open(path).read(), path)):
        if isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module:
            names.add(node.module)
            names.update(f'{node.module}.{alias.name}' for alias in node.names)
    return names


def test_the_flag_helpers_and_the_one_line_errors_import_in_one_direction():
    """utils/flag_defs.py (flags with their bounds) and utils/files.py (atomic writes) import nothing of the
    project; utils/validation.py (the one-line errors, and exit code 4 for a write that failed) builds on them
    only: no circle."""
    project = ('agents', 'envs', 'utils', 'data_gen', 'tools', 'bench', 'main')
    for leaf in ('flag_defs.py', 'files.py'):
        assert not {m for m in imported_modules(os.path.join(ROOT, 'utils', leaf)) if m.startswith(project)}
    assert not {m for m in imported_modules(os.path.join(ROOT, 'utils', 'validation.py'))
                if m.startswith(project) and not m.startswith(('utils.flag_defs', 'utils.files'))}
