"""Objects kept until the process ends, where the process ends at once after its work.

``hybridopt solve`` ends with ``os._exit`` once its files are written (:func:`hybridopt.cli.entry`):
freeing its CasADi objects first — the transcription's expression graphs, the Ipopt solver and
its Functions, about 10 ms on the 20-knot hopper — is work nobody waits for. In that process
(:func:`keep_until_exit` switched on by :func:`keeping`) the solve hands them here; a library
caller, which goes on running, keeps the default: nothing is kept, everything is freed as usual.
"""

from __future__ import annotations

import gc
from typing import Any

_kept: list[Any] = []
_keeping = False


def keeping() -> None:
    """Keep what :func:`keep_until_exit` is given, and collect no garbage while this process
    imports its modules (:func:`started`); called by the program that ends with ``os._exit``."""
    global _keeping
    _keeping = True
    gc.disable()


def started() -> None:
    """The modules are imported: move what exists to the collector's permanent generation (it is
    never freed before the exit) and collect as usual from here on."""
    if _keeping and not gc.isenabled():
        gc.freeze()
        gc.enable()


def keep_until_exit(*objects: Any) -> None:
    """Keep ``objects`` alive until the process exits (when :func:`keeping` was called)."""
    if _keeping:
        _kept.extend(objects)
