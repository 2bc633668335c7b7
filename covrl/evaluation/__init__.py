"""Evaluation: seeded episodes of any policy, scored by the metrics of :mod:`covrl.metrics`."""
