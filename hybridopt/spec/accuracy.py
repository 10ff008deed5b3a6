"""Accuracy settings of a problem file: the ``verify:`` section and ``transcription.refine``.

```yaml
verify: {atol: 1e-2, rtol: 5e-2}        # tolerances of the local check and the replays
transcription:
  refine: {tol: 1e-6, max_rounds: 4}    # mesh refinement on the local error estimate
```
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from hybridopt.spec.diagnostics import Report, check_int, check_mapping, check_number

VERIFY_KEYS = {"atol", "rtol"}
REFINE_KEYS = {"tol", "max_rounds", "max_split"}


@dataclass(frozen=True)
class RefineOptions:
    """Mesh refinement: split intervals whose local error exceeds ``tol``, at most ``max_rounds``
    re-solves, each interval into at most ``max_split`` pieces a round."""

    tol: float = 1e-6
    max_rounds: int = 4
    max_split: int = 4


def check_verify(report: Report, value: Any, model: Any = None) -> dict[str, float]:
    """Return the ``verify:`` section's tolerances (only the keys given)."""
    out: dict[str, float] = {}
    if check_mapping(report, ("verify",), value, VERIFY_KEYS) is None:
        return out
    for key in VERIFY_KEYS & set(value):
        v = check_number(report, ("verify", key), value[key], nonnegative=True)
        if v is not None:
            out[key] = v
    return out


def check_refine(report: Report, value: Any) -> RefineOptions | None:
    """Return ``transcription.refine`` as options (None when absent or false)."""
    path = ("transcription", "refine")
    if value is None or value is False:
        return None
    if value is True:
        return RefineOptions()
    if check_mapping(report, path, value, REFINE_KEYS) is None:
        return None
    d = RefineOptions()
    tol = check_number(report, path + ("tol",), value.get("tol", d.tol), positive=True)
    rounds = check_int(report, path + ("max_rounds",), value.get("max_rounds", d.max_rounds), 1, 20)
    split = check_int(report, path + ("max_split",), value.get("max_split", d.max_split), 2, 16)
    return RefineOptions(tol or d.tol, rounds or d.max_rounds, split or d.max_split)
