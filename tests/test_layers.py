"""The import layers of docs/architecture.md as a contract (setup.cfg, [importlinter]) that import-linter holds:
envs < utils < agents < data_gen < tools < bench | scripts | didactic, subpackages included, function-level
imports included; main.py (a module, which the linter does not take as a root) beside data_gen/. Imports by name
or file path (importlib), which no linter sees, are refused outside the modules setup.cfg names. Then the few
rules below the layers: the file writer and the one-line errors import in one direction, one atomic rename, one
place that opens a pickle."""

import ast
import configparser
import glob
import os
import shutil
import subprocess
import sys

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PROJECT = ('agents', 'data_gen', 'didactic', 'envs', 'tools', 'utils', 'bench', 'main')
LAYERED = ('envs', 'utils', 'agents', 'data_gen', 'tools', 'bench', 'scripts', 'didactic')  # setup.cfg's packages
LINT_IMPORTS = os.path.join(os.path.dirname(sys.executable), 'lint-imports')
DYNAMIC_CALLS = ('import_module', 'spec_from_file_location', '__import__', 'run_path', 'run_module')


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


def lint(root):
    """(exit code, output) of ``lint-imports`` on the tree at ``root`` (its setup.cfg's contract)."""
    proc = subprocess.run([LINT_IMPORTS, '--no-cache'], cwd=root, capture_output=True, text=True, timeout=300,
                          env=dict(os.environ, PYTHONPATH=str(root)))
    return proc.returncode, proc.stdout + proc.stderr


def python_files(root, packages=LAYERED):
    return [f for p in packages for f in glob.glob(os.path.join(root, p, '**', '*.py'), recursive=True)]


def dynamic_imports(root):
    """{file: [calls]} of the layered code and main.py that import by name or by file path."""
    found = {}
    for path in python_files(root) + [os.path.join(root, 'main.py')]:
        calls = sorted({node.func.attr if isinstance(node.func, ast.Attribute) else node.func.id
                        for node in ast.walk(ast.parse(open(path).read(), path)) if isinstance(node, ast.Call)
                        and getattr(node.func, 'attr', getattr(node.func, 'id', None)) in DYNAMIC_CALLS})
        if calls:
            found[os.path.relpath(path, root)] = calls
    return found


def allowed_dynamic_imports(root):
    config = configparser.ConfigParser()
    config.read(os.path.join(root, 'setup.cfg'))
    return set(config['layers:dynamic_imports'])


def test_the_layer_contract_holds():
    code, out = lint(ROOT)
    assert code == 0 and '2 kept, 0 broken' in out, out[-3000:]


def test_main_py_sits_beside_data_gen():
    """main.py may import envs, utils and agents, and nothing above them (data_gen/ is its sibling)."""
    assert imported_packages(os.path.join(ROOT, 'main.py')) & {'data_gen', 'tools', 'bench', 'scripts', 'didactic'} \
        == set()


def test_every_folder_of_layered_code_is_a_package_the_linter_reads():
    """A folder of modules without __init__.py would be outside the contract's view."""
    folders = {os.path.dirname(f) for f in python_files(ROOT)}
    assert sorted(os.path.relpath(d, ROOT) for d in folders if not os.path.exists(os.path.join(d, '__init__.py'))) \
        == []


def test_imports_by_name_only_where_setup_cfg_names_them():
    assert set(dynamic_imports(ROOT)) == allowed_dynamic_imports(ROOT) == {'tools/flag_docs.py'}


@pytest.fixture(scope='module')
def tree_copy(tmp_path_factory):
    """The layered packages' modules, main.py and setup.cfg copied, for escapes to be added to."""
    root = tmp_path_factory.mktemp('tree')
    for package in LAYERED:
        shutil.copytree(os.path.join(ROOT, package), root / package,
                        ignore=lambda d, names: [n for n in names if not n.endswith('.py')
                                                 and not os.path.isdir(os.path.join(d, n))])
    for name in ('setup.cfg', 'main.py'):
        shutil.copy(os.path.join(ROOT, name), root / name)
    return root


ESCAPES = {  # what a newcomer might add -> (files to write, the line the linter must print)
    'utils imports agents': ({'utils/escape.py': 'from agents import agents\n'}, 'utils.escape -> agents'),
    'utils imports bench': ({'utils/escape.py': 'def f():\n    import bench.bench\n'}, 'utils.escape -> bench.bench'),
    'utils imports main.py': ({'utils/escape.py': 'import main\n'}, 'utils.escape -> main'),
    'a subfolder module': ({'utils/deep/__init__.py': '', 'utils/deep/mod.py': 'from tools import sweep\n'},
                           'utils.deep.mod -> tools.sweep'),
    'agents import data_gen': ({'agents/escape.py': 'import data_gen.online_envs\n'},
                               'agents.escape -> data_gen.online_envs'),
}


@pytest.mark.parametrize('case', sorted(ESCAPES))
def test_each_escape_breaks_the_contract(tree_copy, case):
    files, line = ESCAPES[case]
    for name, text in files.items():
        os.makedirs(os.path.dirname(tree_copy / name), exist_ok=True)
        (tree_copy / name).write_text(text)
    try:
        code, out = lint(tree_copy)
    finally:
        for name in files:
            os.remove(tree_copy / name)
        shutil.rmtree(tree_copy / 'utils' / 'deep', ignore_errors=True)
    assert code != 0 and line in out, out[-3000:]


def test_an_import_by_name_outside_the_named_modules_is_found(tree_copy):
    (tree_copy / 'utils' / 'escape.py').write_text('import importlib\n\nagents = importlib.import_module("agents")\n')
    try:
        found = dynamic_imports(tree_copy)
    finally:
        os.remove(tree_copy / 'utils' / 'escape.py')
    assert found['utils/escape.py'] == ['import_module'] and set(found) != allowed_dynamic_imports(tree_copy)


def test_a_folder_without_init_is_found(tree_copy):
    os.makedirs(tree_copy / 'utils' / 'loose')
    (tree_copy / 'utils' / 'loose' / 'mod.py').write_text('import tools\n')
    try:
        folders = {os.path.dirname(f) for f in python_files(tree_copy)}
        missing = [d for d in folders if not os.path.exists(os.path.join(d, '__init__.py'))]
    finally:
        shutil.rmtree(tree_copy / 'utils' / 'loose')
    assert [os.path.relpath(d, tree_copy) for d in missing] == ['utils/loose']


def test_the_import_reader_sees_imports_inside_functions(tmp_path):
    path = tmp_path / 'm.py'
    path.write_text('import os\n\ndef f():\n    from data_gen.online_envs import X\n')
    assert imported_packages(str(path)) == {'os', 'data_gen'}


def test_the_file_writer_needs_only_the_standard_library():
    """Checkpoints, logs, datasets and the results tools all write through utils/files.py: importing it must
    not pull in flax or JAX (a results tool or a data script reading it stays light)."""
    names = imported_packages(os.path.join(ROOT, 'utils', 'files.py'))
    assert names and names <= set(sys.stdlib_module_names), sorted(names - set(sys.stdlib_module_names))


# call -> (the module it must be called on, None for any object; the argument holding the path written, None for
# the object itself)
WRITERS = {'savefig': (None, 0), 'write_text': (None, None), 'write_bytes': (None, None), 'imwrite': (None, 0),
           'mimwrite': (None, 0), 'to_csv': (None, 0), 'write_frames': (None, 0),
           **{name: ('np', 0) for name in ('save', 'savez', 'savez_compressed', 'savetxt')},
           **{name: ('shutil', 1) for name in ('copy', 'copyfile', 'copy2', 'copytree', 'move')}}


def _bound_names(tree):
    """Names bound by ``with atomic_output(...) as NAME`` (a temporary file renamed on success) and by
    ``NAME = io.BytesIO()`` / ``io.StringIO()`` (memory, written out later)."""
    names = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.With):
            names.update(item.optional_vars.id for item in node.items if isinstance(item.optional_vars, ast.Name)
                         and getattr(getattr(item.context_expr, 'func', None), 'id', None) == 'atomic_output')
        elif isinstance(node, ast.Assign) and isinstance(node.value, ast.Call) and \
                getattr(node.value.func, 'attr', None) in ('BytesIO', 'StringIO'):
            names.update(t.id for t in node.targets if isinstance(t, ast.Name))
    return names


def other_writers(path):
    """The lines of ``path`` that write a file other than through utils/files.py: ``open`` in a writing mode,
    a figure, array or table saved, a copy, unless its target is a temporary file of ``atomic_output`` or memory."""
    tree = ast.parse(open(path).read(), path)
    safe, found = _bound_names(tree), []
    for node in ast.walk(tree):
        if not isinstance(node, ast.Call):
            continue
        name = node.func.attr if isinstance(node.func, ast.Attribute) else getattr(node.func, 'id', None)
        if name == 'open':
            mode = node.args[1] if len(node.args) > 1 else next((k.value for k in node.keywords if k.arg == 'mode'),
                                                                 None)
            writing = isinstance(mode, ast.Constant) and any(c in str(mode.value) for c in 'wax+')
            target = node.args[0] if node.args else None
        elif name in WRITERS and isinstance(node.func, ast.Attribute) and \
                WRITERS[name][0] in (None, getattr(node.func.value, 'id', None)):
            index = WRITERS[name][1]
            writing, target = True, (node.func.value if index is None else
                                     node.args[index] if len(node.args) > index else None)
        else:
            continue
        if writing and not (isinstance(target, ast.Name) and target.id in safe):
            found.append(f'{os.path.basename(path)}:{node.lineno} {name}')
    return sorted(found, key=lambda line: int(line.split(':')[1].split()[0]))


def test_every_file_is_written_through_utils_files():
    """Checkpoints, logs, datasets, tables, figures, videos and copies: all atomic, through utils/files.py."""
    files = python_files(ROOT) + [os.path.join(ROOT, 'main.py')]
    found = {os.path.relpath(f, ROOT): other_writers(f) for f in files if not f.endswith(os.path.join('utils',
                                                                                                      'files.py'))}
    assert {f: lines for f, lines in found.items() if lines} == {}


def test_the_writer_finder_finds_a_plain_write(tmp_path):
    path = tmp_path / 'm.py'
    path.write_text('import io, shutil\nfrom utils.files import atomic_output\n\ndef f(fig, p, a):\n'
                    '    open(p, "w").write("x")\n    fig.savefig(p)\n    shutil.copyfile(a, p)\n'
                    '    with atomic_output(p) as tmp:\n        fig.savefig(tmp)\n        open(tmp, "wb")\n'
                    '    buf = io.BytesIO()\n    fig.savefig(buf)\n    open(p).read()\n')
    assert other_writers(str(path)) == ['m.py:5 open', 'm.py:6 savefig', 'm.py:7 copyfile']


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


def test_no_module_shadows_the_standard_library():
    """A script run by path (``python tools/plot_maps.py``) has its folder first on sys.path: a module there named
    like a standard-library one (a ``numbers.py``) would be imported by numpy in its place."""
    clashes = [path for path in glob.glob(os.path.join(ROOT, '*', '*.py')) + glob.glob(os.path.join(ROOT, '*.py'))
               if '.venv' not in path and os.path.basename(path)[:-3] in sys.stdlib_module_names]
    assert clashes == []
