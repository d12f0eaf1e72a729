"""Didactic examples of the paper (Sec. 4.2, Sec. 4.5 / Lemma 1, App. A.1, A.2).

Pure numpy + matplotlib; no RL stack needed. Run each script from the repo root, e.g.
``python -m didactic.random_walk_1d``. See ``didactic/README.md``.
"""
