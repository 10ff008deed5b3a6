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
        table = read_csv(path)
        model = getattr(tr, "model", None)
        used = ["t", *getattr(model, "state_names", []), *getattr(model, "input_names", [])]
        bad = [c for c in used if c in table.columns and not np.all(np.isfinite(table.columns[c]))]
        if bad:  # a blank, truncated or NaN cell: say which, before Ipopt sees an invalid number
            raise GuessError(f"{path}: column(s) {', '.join(bad)} hold empty or non-finite values "
                             "(a truncated or edited file?)")
        w0 = tr.guess_from_table(table, path)
    except (GuessError, ValueError) as exc:
        raise GuessError(f"{source}: guess.csv: cannot seed this problem: {exc}") from None
    if not np.all(np.isfinite(w0)):
        raise GuessError(f"{source}: guess.csv: {path} gives a start point with non-finite values")
    return w0
