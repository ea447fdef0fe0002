"""Offline studies of tetherctl, apart from any command line: the paper's evaluation (Sections
3.5 and 5: cases, runs, scores, claims, report, pipeline), the V-system design report (Section
2), plant simulation runs and the performance benchmarks. Figures are drawn by
:mod:`app.plotting`; the ``tetherctl`` commands in :mod:`app.cli` only parse and print."""
