"""One line for a bad value: the entry points print what was wrong (the key, the value, what is
allowed) and exit with status 2, with no traceback unless ``HYDRA_FULL_ERROR=1`` asks for one,
as it does for Hydra's own errors."""

from __future__ import annotations

import functools
import os
import sys
from collections.abc import Callable


def readable_errors(prog: str) -> Callable:
    """Wrap an entry point's task function: a ``ValueError`` (every check of a config, an env
    argument or a checkpoint raises one) becomes ``<prog>: error: <message>`` and exit 2."""
    def wrap(task: Callable) -> Callable:
        @functools.wraps(task)
        def run(*args, **kwargs):
            try:
                return task(*args, **kwargs)
            except ValueError as error:
                if os.environ.get("HYDRA_FULL_ERROR") == "1":
                    raise
                print(f"{prog}: error: {error}", file=sys.stderr)
                raise SystemExit(2) from None
        return run
    return wrap
