"""tools.sync_readme: README blocks copied from results/ tables, and the repository's README in sync."""

import os

import pytest

from tools import sync_readme

SOURCE = ('# Table 1\n\n| task | a |\n| --- | --- |\n| t | 1 |\n\n## By agent\n\n| agent | t |\n| --- | --- |\n'
          '| A | 1.0 ± 0.0 (n=1) |\n| B | 2.0 ± 0.5 (n=2) |\n\n## Unfinished or missing runs\n\nNone.\n')
README = ('# Project\n\nIntro.\n\n<!-- synced from results/t1.md "By agent" -->\n| old | table |\n<!-- end synced -->\n\n'
          'Reading: kept as written.\n')


def write(path, text):
    os.makedirs(os.path.dirname(path), exist_ok=True)
    with open(path, 'w') as f:
        f.write(text)


def test_sync_copies_the_section_table_and_check_reports_stale(tmp_path, capsys):
    write(str(tmp_path / 'results' / 't1.md'), SOURCE)
    readme = str(tmp_path / 'README.md')
    write(readme, README)
    with pytest.raises(SystemExit, match='out of date for results/t1.md "By agent"'):
        sync_readme.main([readme, '--check'])
    assert open(readme).read() == README  # --check changes nothing
    sync_readme.main([readme])
    text = open(readme).read()
    assert text == README.replace('| old | table |\n', '| agent | t |\n| --- | --- |\n| A | 1.0 ± 0.0 (n=1) |\n'
                                                       '| B | 2.0 ± 0.5 (n=2) |\n')
    assert sync_readme.main([readme, '--check']) == 0
    sync_readme.main([readme])  # idempotent
    assert open(readme).read() == text
    assert 'block(s) updated' in capsys.readouterr().out


def test_sync_errors_name_the_missing_file_or_heading(tmp_path):
    readme = str(tmp_path / 'README.md')
    write(readme, README)
    with pytest.raises(SystemExit, match='results/t1.md .* does not exist; run tools.aggregate'):
        sync_readme.main([readme])
    write(str(tmp_path / 'results' / 't1.md'), SOURCE.replace('## By agent', '## Other'))
    with pytest.raises(SystemExit, match='has no "## By agent" heading'):
        sync_readme.main([readme])
    assert open(readme).read() == README


def test_repository_readme_shows_the_committed_tables():
    """Fails when results/ was re-aggregated and the README not synced (python -m tools.sync_readme)."""
    with open(os.path.join(sync_readme.REPO_ROOT, 'README.md')) as f:
        text = f.read()
    assert sync_readme.BLOCK.search(text), 'README.md has no synced block'
    _, stale = sync_readme.synced(text)
    assert stale == []
