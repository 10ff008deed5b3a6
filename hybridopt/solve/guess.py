"""Start points: the spec's linear guess, or an earlier solution's CSV interpolated onto the NLP."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from hybridopt.errors import GuessError
from hybridopt.output.files import read_csv
from hybridopt.transcription.base import Transcription


def initial_point(tr: Transcription, guess: str | Path, source: Path | None = None) -> np.ndarray:
    """Return the NLP start point of ``guess``: "linear", or the path of a solution CSV."""
    if guess == "linear":
        return tr.linear_guess()
    path = Path(guess)
    try:
        return tr.guess_from_table(read_csv(path), path)
    except (GuessError, ValueError) as exc:
        raise GuessError(f"{source}: guess.csv: cannot seed this problem: {exc}") from None
