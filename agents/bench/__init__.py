"""The benchmark: :mod:`~agents.bench.protocol` (scenarios, held-out set, seeded starts),
:mod:`~agents.bench.runs` (episodes, cells, CSV), :mod:`~agents.bench.stats` (intervals,
IQM, ranks), :mod:`~agents.bench.board` and :mod:`~agents.bench.report` (the leaderboard),
:mod:`~agents.bench.plots`, :mod:`~agents.bench.provenance`, :mod:`~agents.bench.blocks`
(generated pages) and :mod:`~agents.bench.outputs`; ``agents/cli/benchmark.py`` is its
command line."""
