"""``covrl-report DIR [DIR ...] --out OUTDIR``: section IV's tables and figures from the
result files of trainings and baseline evaluations (:mod:`covrl.analysis.report`)."""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from pathlib import Path

from covrl.analysis.report import write_report


def main(argv: Sequence[str] | None = None) -> None:
    parser = argparse.ArgumentParser(
        prog="covrl-report",
        description="Table I (against the paper's values), Figs. 4-6 and rollout GIFs from the "
                    "results.json files of trainings and baseline evaluations.")
    parser.add_argument("dirs", nargs="+", type=Path, metavar="DIR",
                        help="folders searched recursively for results.json")
    parser.add_argument("--out", type=Path, default=Path("report"),
                        help="output folder (default: ./report)")
    parser.add_argument("--gifs", action="store_true",
                        help="also copy one rollout GIF per configuration into OUTDIR/gifs/ "
                             "(large: docs/results/gifs/ is ignored by git)")
    parser.add_argument("--gif-every", type=int, default=1, metavar="K",
                        help="with --gifs, keep every K-th frame (default: 1, all)")
    parser.add_argument("--evaluations", action="store_true",
                        help="score each trained policy by its covrl-evaluate result "
                             "(evaluation.json, e.g. eval=test's) instead of its training's "
                             "results.json; every run must be scored on the same start states")
    args = parser.parse_args(argv)
    if args.gif_every < 1:
        parser.error(f"--gif-every={args.gif_every} is not allowed: it must be >= 1")
    write_report(args.dirs, args.out, gifs=args.gifs, gif_every=args.gif_every,
                 evaluations=args.evaluations)


if __name__ == "__main__":
    main()
