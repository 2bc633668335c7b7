"""covrl-report's layer: reading result files, statistics, tables and figures; no torch."""
