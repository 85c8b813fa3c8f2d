"""Progress of a running batch: a thread reads the steps the loop has recorded while it runs.

The compiled loop releases the GIL (``nogil``) and writes the last recorded
step of run ``i`` into ``STAT[i, 1]`` (status ``STAT[i, 0]`` stays -1 until
the run ends), so a watcher thread can show a bar over ``B * n`` steps
without the loop doing anything else. The bar is tqdm's (a core dependency).
"""

from __future__ import annotations

import threading
from typing import Any

import numpy as np

__all__ = ["Progress", "Compiling"]


class _Bar:
    """A tqdm bar (made by :meth:`_open`) that a daemon thread refreshes every ``interval`` s (:meth:`_tick`)."""

    interval: float
    bar: Any = None

    def _open(self) -> Any:
        raise NotImplementedError

    def _tick(self) -> None:
        self.bar.refresh()

    def _watch(self) -> None:
        while not self._stop.wait(self.interval):
            self._tick()

    def __enter__(self):
        self._stop = threading.Event()
        self.bar = self._open()
        self._thread = threading.Thread(target=self._watch, name=f"slidingmode-{type(self).__name__}", daemon=True)
        self._thread.start()
        return self

    def __exit__(self, *exc: Any) -> None:
        self._stop.set()
        self._thread.join()
        self._tick()
        self.bar.close()


class Progress(_Bar):
    """Context manager: a tqdm bar over the steps of every run in ``STAT`` while the loop fills it.

    Parameters
    ----------
    STAT : ndarray, shape (B, 4)
        The loop's status array (column 0: -1 while running; column 1: last recorded step).
    n : int
        Steps per run.
    desc : str
        Bar label.
    interval : float
        Seconds between two reads of ``STAT``.
    """

    def __init__(self, STAT: np.ndarray, n: int, desc: str = "simulate", interval: float = 0.2) -> None:
        self.STAT, self.n, self.desc, self.interval = STAT, int(n), desc, float(interval)

    def steps_done(self) -> int:
        """Steps completed over the batch (a finished run counts all of its ``n`` steps)."""
        finished = self.STAT[:, 0] >= 0
        return int(self.n * np.count_nonzero(finished) + np.sum(self.STAT[~finished, 1]))

    def _tick(self) -> None:
        self.bar.update(self.steps_done() - self.bar.n)

    def _open(self) -> Any:
        from tqdm.auto import tqdm

        B = self.STAT.shape[0]
        # leave=None: the bar stays when it is the only one, and goes when nested under the CLI's bar of cases
        return tqdm(total=B * self.n, desc=self.desc, unit="step", unit_scale=True, dynamic_ncols=True,
                    leave=None, postfix=f"{B} run{'s' if B > 1 else ''}")


class Compiling(_Bar):
    """Context manager: a status line ``compiling <what> (first use; cached in <dir>) 3.2 s`` while a loop compiles.

    Shown instead of a progress bar stuck at 0 % while Numba compiles a loop the
    process has not run yet (the time is spent once per structure and machine:
    the on-disk cache serves later processes).
    """

    def __init__(self, what: str, where: str | None, interval: float = 0.5) -> None:
        self.text = f"compiling {what} (first use; {'cached in ' + where if where else 'not cached: the cache is off'})"
        self.interval = float(interval)

    def _open(self) -> Any:
        from tqdm.auto import tqdm

        return tqdm(total=None, desc=self.text, bar_format="{desc} {elapsed}", leave=None, dynamic_ncols=True)
