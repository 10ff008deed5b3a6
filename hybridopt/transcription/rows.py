"""The constraint rows of an NLP as a transcription adds them: expressions, bounds, and where each
entry sits (its group, knot and row), in the order they are added."""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from hybridopt.transcription.phases import GroupIndex


@dataclass
class PhaseBlock:
    """A phase's share of the NLP: its variables ``w[start:stop]``, its rows ``g[first:end]``,
    and a key equal for phases whose rows are the same functions of their own variables (same
    mode, knots, mesh, fixed duration, and the same calls of :meth:`Rows.add`)."""

    start: int
    stop: int
    first: int
    end: int
    key: tuple


@dataclass
class AddCall:
    """One call of :meth:`Rows.add`: what it was given, before ``keep`` left entries out."""

    label: str
    size: int  # entries before ``keep``
    signature: tuple  # bounds, knots, rows and names of all entries, as bytes
    kept: np.ndarray | None  # the entries kept (indices into the call's), None: all


class Rows:
    """Constraint groups ``lbg ≤ g ≤ ubg`` in the order added, with their labels and indices."""

    def __init__(self) -> None:
        self.parts: list[ca.SX] = []
        self.lbg_parts: list[np.ndarray] = []
        self.ubg_parts: list[np.ndarray] = []
        #: (label, first entry, entry after the last) per group
        self.groups: list[tuple[str, int, int]] = []
        #: per group: the knot and row of each entry
        self.index: list[GroupIndex] = []
        #: every call with entries, kept or not
        self.calls: list[AddCall] = []

    @property
    def count(self) -> int:
        """Return the number of entries added so far."""
        return self.groups[-1][2] if self.groups else 0

    def add(self, label: str, expr: ca.SX, lo, hi, knots=None, rows: list[str] | None = None,
            keep: np.ndarray | None = None) -> None:
        """Add the entries of ``expr`` (column k at ``knots[k]``, row i named ``rows[i]``) with
        bounds ``lo``/``hi`` (broadcast); ``keep`` (the shape of ``expr``) leaves entries out."""
        r = max(expr.size1(), 1)
        cols = np.asarray(knots if knots is not None else np.full(expr.size2(), -1), int)
        expr = ca.vec(expr)
        n = expr.numel()
        if n == 0:
            return
        at_knot, at_row = np.repeat(cols, r)[:n], np.tile(np.arange(r), n // r)
        lo = np.broadcast_to(np.asarray(lo, float), (n,))
        hi = np.broadcast_to(np.asarray(hi, float), (n,))
        kept = None
        if keep is not None:
            kept = np.flatnonzero(np.asarray(keep, bool).ravel(order="F"))
        self.calls.append(AddCall(label, n, (lo.tobytes(), hi.tobytes(), at_knot.tobytes(),
                                             at_row.tobytes(), tuple(rows or ())), kept))
        if kept is not None:
            expr, lo, hi = expr[kept.tolist()], lo[kept], hi[kept]
            at_knot, at_row = at_knot[kept], at_row[kept]
            n = len(kept)
        if n == 0:
            return
        self.index.append(GroupIndex(at_knot, at_row, rows))
        start = self.count
        self.parts.append(expr)
        self.lbg_parts.append(lo)
        self.ubg_parts.append(hi)
        self.groups.append((label, start, start + n))

    def signature(self, first_call: int, prefix: str) -> tuple:
        """Return what the calls from ``first_call`` on were given apart from their expressions:
        labels (``prefix`` taken off), sizes, bounds, indices and the entries kept.

        A phase whose rows leave entries out shares no template with one that keeps them: the
        template's Hessian would hold the left-out rows' structural entries (as explicit zeros),
        and Ipopt's KKT matrix would not be the one CasADi's own derivatives give."""
        return tuple((c.label.removeprefix(prefix), c.size, c.signature,
                      None if c.kept is None else c.kept.tobytes()) for c in self.calls[first_call:])

    def g(self) -> ca.SX:
        return ca.vertcat(*self.parts) if self.parts else ca.SX(0, 1)

    def lbg(self) -> np.ndarray:
        return np.concatenate(self.lbg_parts) if self.lbg_parts else np.zeros(0)

    def ubg(self) -> np.ndarray:
        return np.concatenate(self.ubg_parts) if self.ubg_parts else np.zeros(0)
