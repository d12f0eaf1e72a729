"""tools.doc_links: broken relative links and anchors are found, and the repository has none."""

from tools import doc_links


def write(path, text):
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text, encoding='utf-8')
    return str(path)


def test_heading_ids_follow_github():
    assert doc_links.heading_id("Results (`table3.md`)") == 'results-table3md'
    assert doc_links.heading_id("Table 1's flat value learners") == 'table-1s-flat-value-learners'
    assert doc_links.heading_id('Seeds 3-7 of HIQL on D_high and -teleport') == 'seeds-3-7-of-hiql-on-d_high-and--teleport'
    assert doc_links.anchors('# A\n\n## A\n\n## A\n') == {'a', 'a-1', 'a-2'}


def test_broken_file_and_anchor_are_reported_and_good_ones_are_not(tmp_path):
    write(tmp_path / 'docs' / 'guide.md', '# Guide\n\n## Set up (`pip`)\n')
    readme = write(tmp_path / 'README.md', '\n'.join([
        '# Top',
        '[ok](docs/guide.md) [ok anchor](docs/guide.md#set-up-pip) [self](#top) [web](https://x.org/a.md)',
        '[gone](docs/missing.md) [bad anchor](docs/guide.md#setup) [bad self](#bottom)',
    ]))
    assert [link for link, _ in doc_links.broken_links(readme)] == [
        'docs/missing.md', 'docs/guide.md#setup', '#bottom']
    assert doc_links.main(['--root', str(tmp_path)]) == 1


def test_links_and_headings_in_code_blocks_are_code(tmp_path):
    readme = write(tmp_path / 'README.md', '# Top\n\n```bash\n# not a heading\necho "[x](nowhere.md)"\n```\n[t](#top)\n')
    assert doc_links.broken_links(readme) == []
    assert doc_links.anchors(open(readme).read()) == {'top'}


def test_the_repository_has_no_broken_links(capsys):
    assert doc_links.main([]) == 0, capsys.readouterr().out
