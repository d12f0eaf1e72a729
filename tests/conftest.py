"""Shared fixtures."""

import pytest

from tests.helpers import toy_rows, write_npz


@pytest.fixture
def toy_file(tmp_path):
    """Two episodes of 5 stored rows (the worked example of OGBench's loader)."""
    return write_npz(tmp_path / 'toy-maze-navigate-v0.npz', toy_rows([5, 5]))
