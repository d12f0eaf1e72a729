"""docs/architecture.md's layer rule, read from the imports themselves (function-level ones included):
utils/ and agents/ import neither data_gen/ nor tools/, envs/ imports nothing of the project, and main.py
nothing from tools/."""

import ast
import glob
import os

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


@pytest.mark.parametrize('layer,forbidden', [('utils', {'data_gen', 'tools'}), ('agents', {'data_gen', 'tools'}),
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
