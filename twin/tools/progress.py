"""Progress of a command made of a few long steps (``twin render``, ``twin import``, the
compare figures): one tqdm bar on stderr whose description names the step running, so a user
sees what takes the time. Loops over many items use tqdm directly (the mission, sweeps)."""

from __future__ import annotations

from collections.abc import Callable, Iterator
from contextlib import contextmanager

from tqdm import tqdm


@contextmanager
def step_bar(desc: str, n_steps: int, enabled: bool = True) -> Iterator[Callable[[str], None]]:
    """``with step_bar("render", 3) as step: step("build scene"); ...; step("write PNG")``:
    each ``step(name)`` closes the previous step and names the next; the bar is complete when
    the block ends without an error. Shown only when stderr is a terminal (tqdm's
    ``disable=None``: logs and captured output stay clean) and cleared when the block raises,
    so a bad input still ends in its one line."""
    bar = tqdm(total=n_steps, desc=desc, unit="step", disable=None if enabled else True,
               bar_format="{desc} ({n_fmt}/{total_fmt} steps, {elapsed})")
    started = [False]

    def step(name: str) -> None:
        if started[0]:
            bar.update(1)
        started[0] = True
        bar.set_description_str(f"{desc}: {name}")

    try:
        yield step
    except BaseException:
        bar.leave = False
        bar.close()
        raise
    if started[0]:
        bar.update(1)
    bar.set_description_str(f"{desc}: done")
    bar.close()
