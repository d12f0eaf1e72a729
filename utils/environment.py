"""What a run ran on, kept beside its logs as ``environment.json``.

The same seed gives the same numbers only on the same software and hardware: a different jax
version or CPU changes floating-point results in the last bits, and training amplifies those into
different curves within a few thousand updates. So each start of a run (the first and every
``--resume``) appends one entry: the step it started from, the project's commit (``-dirty`` when
tracked files differ from it, as in the sweep's cell logs), the package versions and the device.
Reading two runs' entries says whether a digit-for-digit match is to be expected.
"""

import json
import os
import platform
import subprocess
import sys
import time
from importlib import metadata

# Only the standard library at import time: tools/ (sweep, aggregate) read the commit from here and
# start without JAX or flax.

FILE = 'environment.json'
PACKAGES = ('jax', 'jaxlib', 'flax', 'optax', 'numpy', 'mujoco', 'ogbench')
REPO_ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def checkout_commit(mark_dirty=False):
    """This checkout's short commit ('unknown' outside git); ``mark_dirty`` appends ``-dirty`` when
    tracked files differ from it. Tags are ignored, so the answer is always a commit hash."""
    cmd = ['git', 'describe', '--always', '--abbrev=7', '--exclude=*'] + (['--dirty'] if mark_dirty else [])
    try:
        out = subprocess.run(cmd, cwd=REPO_ROOT, capture_output=True, text=True, timeout=10)
    except (OSError, subprocess.SubprocessError):
        return 'unknown'
    return out.stdout.strip() if out.returncode == 0 and out.stdout.strip() else 'unknown'


def cpu_model():
    """The CPU's model name (Linux: /proc/cpuinfo), else what ``platform`` says."""
    try:
        with open('/proc/cpuinfo') as f:
            for line in f:
                if line.startswith('model name'):
                    return line.split(':', 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def package_versions(names=PACKAGES):
    versions = {}
    for name in names:
        try:
            versions[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            versions[name] = None
    return versions


def describe(start_step):
    """One entry: this process's software and hardware, and the step it starts training from."""
    import jax  # here, so that tools can read the commit without loading JAX
    devices = jax.devices()
    return dict(start_step=int(start_step), started=time.strftime('%Y-%m-%d %H:%M:%S'),
                commit=checkout_commit(mark_dirty=True), python=platform.python_version(),
                packages=package_versions(), backend=jax.default_backend(),
                devices=sorted({d.device_kind for d in devices}), device_count=len(devices), cpu=cpu_model(),
                cpu_count=os.cpu_count(), system=f'{platform.system()} {platform.release()}',
                executable=sys.executable)


def read(run_dir):
    """The entries written so far (a list, oldest first; empty when there is no file yet)."""
    path = os.path.join(run_dir, FILE)
    if not os.path.exists(path):
        return []
    with open(path) as f:
        return json.load(f)


def record(run_dir, entry):
    """Append ``entry`` (from :func:`describe`) to ``run_dir/environment.json``, keeping the entries of
    earlier starts, those before its ``start_step`` (a restart from step 0 with ``--overwrite`` keeps
    none). Written atomically."""
    from utils.log_utils import write_json  # here: it loads flax
    kept = [e for e in read(run_dir) if e.get('start_step', 0) < entry['start_step']]
    write_json(os.path.join(run_dir, FILE), kept + [entry])
