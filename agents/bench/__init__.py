"""The benchmark's protocol: scenario suites, episode runs, statistics and result tables."""
