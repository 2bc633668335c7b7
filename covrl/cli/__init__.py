"""The entry points (covrl-train, covrl-evaluate, covrl-baseline, covrl-report), each thin."""
