"""Stopping a training run at a safe point on Ctrl-C or SIGTERM (what schedulers preempt with).

The first signal only asks: the loop finishes its current iteration (collection and PPO
update), saves its checkpoint and then stops, so the checkpoint holds whole iterations only.
Raising at the signal instead can land inside torch's autograd engine, and the process then
hangs (2 of 12 TERMs at random moments, each inside ``backward``). A second signal raises
``KeyboardInterrupt`` at once, as Python does by default.
"""

from __future__ import annotations

import os
import signal

SIGNALS = (signal.SIGINT, signal.SIGTERM)


class StopRequest:
    """While active (a context manager), Ctrl-C and SIGTERM set it; it is true once asked."""

    def __init__(self):
        self.signum: int | None = None
        self._previous: dict[int, object] = {}

    def __bool__(self) -> bool:
        return self.signum is not None

    def _ask(self, signum, frame) -> None:
        if self:
            raise KeyboardInterrupt
        self.signum = signum

    def __enter__(self) -> StopRequest:
        # getsignal is None for a handler installed outside Python: give back the default
        self._previous = {s: signal.signal(s, self._ask) or signal.SIG_DFL for s in SIGNALS}
        return self

    def __exit__(self, *exc) -> None:
        for s, handler in self._previous.items():
            signal.signal(s, handler)

    def end(self) -> None:
        """End as the signal asked, once the run is saved. Ctrl-C raises ``KeyboardInterrupt``.
        SIGTERM ends the process with its default action: a multirun whose runs share one
        process (Hydra's basic launcher, joblib with one job) would otherwise count the
        interrupt as one run's failure and start the next run."""
        if self.signum != signal.SIGTERM:
            raise KeyboardInterrupt
        signal.signal(signal.SIGTERM, signal.SIG_DFL)
        os.kill(os.getpid(), signal.SIGTERM)
