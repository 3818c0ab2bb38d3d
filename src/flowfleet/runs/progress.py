"""The progress bar of a run: simulated seconds of one scenario (tqdm)."""

from __future__ import annotations

from collections.abc import Callable, Iterator
from contextlib import contextmanager

__all__ = ["simulated_time_bar"]


@contextmanager
def simulated_time_bar(name: str, t_final: float,
                       show: bool) -> Iterator[Callable[[float], None] | None]:
    """A bar over the ``t_final`` simulated seconds of run ``name``, closed on leaving.

    Yields the callback the simulator or the ground-station loop calls with the time it
    reached, or None when ``show`` is false. tqdm draws nothing when the output is not a
    terminal (``disable=None``) and redraws at most twice a second.
    """
    if not show:
        yield None
        return
    from tqdm import tqdm

    bar = tqdm(total=t_final, unit="s(sim)", desc=name, leave=False, mininterval=0.5,
               disable=None)

    def advance(t: float) -> None:
        bar.update(min(t, t_final) - bar.n)

    try:
        yield advance
    finally:
        bar.close()
