"""Published numbers printed beside our tables: the paper's Tables 1-3 and OGBench's benchmark table.

Success rates in percent. Sources:

* ``PAPER_TABLE1/2/3``: the DreamHIQL paper (Tables 1, 2, 3), copied by hand; the paper reports no standard deviations there.
* ``OGBENCH``: OGBench's main table (mean, std over 8 seeds; Park et al., ICLR 2025), transcribed without a
  check against the paper's PDF: a sanity band, not a citation.

The paper's rows are named ``human-medium``, ``ant-giant``, ...; here they are keyed by the full
OGBench dataset names. One decision: in the paper's Table 1 the benchmark columns (GCBC .. CRL,
copied from OGBench) of the rows labelled "ant-giant" and "ant-large" hold OGBench's antmaze-large
and antmaze-giant numbers respectively (0/0/0/14/16 are OGBench's antmaze-giant numbers), so those
columns are filed under the swapped tasks. The HIQL and "Ours" columns (the authors' own runs) are
filed under the labels as printed: they agree with Table 3's rows of the same label (HIQL 69 vs the
"All expert data" 68.55 on ant-giant) and with OGBench's HIQL (antmaze-giant 65, antmaze-large 91)
better than the swapped reading would.
"""

AGENTS_T1 = ('gcbc', 'gcivl', 'gciql', 'qrl', 'crl', 'hiql', 'dream_hiql')

_T1_ROWS = {  # paper row label -> GCBC, GCIVL, GCIQL, QRL, CRL, HIQL, Ours (as printed)
    'human-medium': (8, 24, 27, 21, 60, 76, 80),
    'human-large': (1, 2, 2, 5, 24, 20, 27),
    'human-giant': (0, 0, 0, 1, 3, 10, 17),
    'point-teleport': (31, 44, 25, 9, 4, 20, 32),
    'ant-medium': (29, 72, 71, 88, 95, 96, 96),
    'ant-giant': (24, 16, 34, 75, 83, 69, 74),
    'ant-large': (0, 0, 0, 14, 16, 82, 92),
    'ant-teleport': (26, 39, 35, 35, 53, 47, 52),
}
PAPER_LABELS = {
    'human-medium': 'humanoidmaze-medium-navigate-v0',
    'human-large': 'humanoidmaze-large-navigate-v0',
    'human-giant': 'humanoidmaze-giant-navigate-v0',
    'point-teleport': 'pointmaze-teleport-navigate-v0',
    'ant-medium': 'antmaze-medium-navigate-v0',
    'ant-large': 'antmaze-large-navigate-v0',
    'ant-giant': 'antmaze-giant-navigate-v0',
    'ant-teleport': 'antmaze-teleport-navigate-v0',
}
_BENCHMARK_COLUMNS_ROW = {'ant-giant': 'ant-large', 'ant-large': 'ant-giant'}  # see the module docstring


def _table1():
    table = {}
    for label, values in _T1_ROWS.items():
        for i, agent in enumerate(AGENTS_T1):
            benchmark_column = agent not in ('hiql', 'dream_hiql')
            task_label = _BENCHMARK_COLUMNS_ROW.get(label, label) if benchmark_column else label
            table[(PAPER_LABELS[task_label], agent)] = float(values[i])
    return table


PAPER_TABLE1 = _table1()  # (task, agent) -> percent

# Table 2, antmaze-teleport: suboptimal transitions -> (with warm-up, without warm-up).
PAPER_TABLE2 = {
    ('antmaze-teleport-navigate-v0', n * 100_000, warmup): value
    for n, with_w, without_w in zip(
        range(1, 11),
        (50.95, 46.50, 48.40, 47.10, 49.50, 51.40, 47.90, 49.60, 49.10, 50.20),
        (41.10, 36.15, 34.75, 36.30, 35.40, 36.55, 36.20, 38.55, 33.85, 33.35))
    for warmup, value in (('on', with_w), ('off', without_w))
}

# Table 3: Baseline (HIQL on D_high + D_low merged), Ablations (HIQL, all expert data = D_high), Ours.
_T3_ROWS = {
    'human-medium': (34.80, 75.55, 79.99),
    'human-large': (14.85, 19.90, 26.75),
    'human-giant': (2.70, 9.70, 17.30),
    'point-teleport': (22.80, 20.00, 32.00),
    'ant-medium': (89.35, 95.99, 95.80),
    'ant-giant': (24.65, 68.55, 74.35),
    'ant-large': (81.35, 82.30, 91.75),
    'ant-teleport': (48.80, 47.15, 51.65),
}
PAPER_TABLE3 = {(PAPER_LABELS[label], agent): value
                for label, values in _T3_ROWS.items()
                for agent, value in zip(('hiql_merged', 'hiql', 'dream_hiql'), values)}

# Figs. 4-5 have no numbers in the text; the improvement of Ours over "All expert data" in Table 3
# is what they plot, so it is drawn as the paper's reference points.
PAPER_IMPROVEMENT = {task: PAPER_TABLE3[(task, 'dream_hiql')] - PAPER_TABLE3[(task, 'hiql')]
                     for task in PAPER_LABELS.values()}

# Free cells of each maze (OGBench's maze maps): the x axis of Figs. 4-5.
FREE_CELLS = dict(medium=26, large=46, giant=86, teleport=45)

_OGB_AGENTS = ('gcbc', 'gcivl', 'gciql', 'qrl', 'crl', 'hiql')
_OGB_ROWS = {
    'pointmaze-medium-navigate-v0': ((9, 6), (63, 6), (53, 8), (82, 5), (29, 7), (79, 5)),
    'pointmaze-large-navigate-v0': ((29, 6), (45, 5), (34, 3), (86, 9), (39, 7), (58, 5)),
    'pointmaze-giant-navigate-v0': ((1, 2), (0, 0), (0, 0), (68, 7), (27, 10), (46, 9)),
    'pointmaze-teleport-navigate-v0': ((25, 3), (45, 3), (24, 7), (8, 4), (24, 6), (18, 4)),
    'antmaze-medium-navigate-v0': ((29, 4), (72, 8), (71, 4), (88, 3), (95, 1), (96, 1)),
    'antmaze-large-navigate-v0': ((24, 2), (16, 5), (34, 4), (75, 6), (83, 4), (91, 2)),
    'antmaze-giant-navigate-v0': ((0, 0), (0, 0), (0, 0), (14, 3), (16, 3), (65, 5)),
    'antmaze-teleport-navigate-v0': ((26, 3), (39, 3), (35, 5), (35, 5), (53, 2), (42, 3)),
    'humanoidmaze-medium-navigate-v0': ((8, 2), (24, 2), (27, 2), (21, 8), (60, 4), (89, 2)),
    'humanoidmaze-large-navigate-v0': ((1, 0), (2, 1), (2, 1), (5, 1), (24, 4), (49, 4)),
    'humanoidmaze-giant-navigate-v0': ((0, 0), (0, 0), (0, 0), (1, 0), (3, 2), (12, 4)),
    'antmaze-medium-explore-v0': ((2, 1), (19, 3), (13, 2), (1, 1), (3, 2), (37, 10)),
    'antmaze-large-explore-v0': ((0, 0), (10, 3), (0, 0), (0, 0), (0, 0), (4, 5)),
    'antmaze-teleport-explore-v0': ((2, 1), (32, 2), (7, 3), (2, 2), (20, 2), (34, 15)),
}
OGBENCH = {(task, agent): (float(m), float(s)) for task, row in _OGB_ROWS.items()
           for agent, (m, s) in zip(_OGB_AGENTS, row)}  # (task, agent) -> (mean, std) percent
