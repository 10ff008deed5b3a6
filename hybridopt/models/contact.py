"""The contact model of the contact-implicit method: coordinates, velocities, M(q), forces, contacts."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from hybridopt.models.symbols import ModelError, Number, PathConstraint, _as_sx, _MechanicalSymbols

#: a knot whose signed distance is at most this [m] counts as in contact (schedules, replays)
CONTACT_GAP = 1e-5


@dataclass
class Contact:
    """One contact: signed distance φ(q) ≥ 0, optional tangent coordinate and friction coefficient."""

    name: str
    distance: ca.SX
    tangent: ca.SX | None = None
    friction: ca.SX | float | None = None


class ContactModel(_MechanicalSymbols):
    """Coordinates q, velocities v (= q'), inputs, mass matrix M(q), forces(q, v, u), contacts."""

    kind = "contact"

    def __init__(self, name: str = "model"):
        super().__init__(name)
        self.mass: ca.SX | None = None
        self.forces: ca.SX | None = None
        self.contacts: dict[str, Contact] = {}
        #: per-knot labels of the contact schedule: active contact set -> label
        self.mode_labels: dict[tuple[str, ...], str] = {}

    def plottable_names(self) -> list[str]:
        """Return states, inputs and the contact-force columns (``<contact>.normal``/``.tangent``)."""
        forces = [f"{c}.{part}" for c in self.contacts for part in ("normal", "tangent")]
        return [*self.state_names, *self.input_names, *forces]

    def set_mass(self, mass: ca.SX | Sequence[Sequence[Any]]) -> None:
        """Set the mass matrix M(q) (nq × nq, symmetric positive definite)."""
        if not isinstance(mass, ca.SX):
            mass = ca.vertcat(*[ca.horzcat(*[_as_sx(e) for e in row]) for row in mass])
        if mass.shape != (self.nq, self.nq):
            raise ModelError(f"mass matrix has shape {mass.shape}, expected ({self.nq}, {self.nq})")
        self.mass = mass

    def mass_problem(self, overrides: Mapping[str, Number] | None = None) -> str | None:
        """Return why M(q) is not symmetric positive definite (checked at q = 0 and one more point),
        or None. A mass matrix singular at every sampled q makes every solve meaningless."""
        if self.mass is None or self.nq == 0:
            return None
        M = ca.Function("M", [self.q], [self._substitute(self.mass, self.resolved_params(overrides))])
        seen = []
        for q in (np.zeros(self.nq), 0.3 + 0.1 * np.arange(self.nq)):
            m = np.array(M(q), dtype=float)
            if not np.all(np.isfinite(m)):
                seen.append(f"not finite at q = {q.tolist()}")
                continue
            if not np.allclose(m, m.T, rtol=1e-9, atol=1e-12):
                return f"the mass matrix is not symmetric at q = {q.tolist()}: {m.tolist()}"
            low = float(np.min(np.linalg.eigvalsh(m)))
            if low > 1e-12 * max(1.0, float(np.max(np.abs(m)))):
                return None
            seen.append(f"singular or not positive definite at q = {q.tolist()} (smallest "
                        f"eigenvalue {low:.3g})")
        return "the mass matrix is " + "; ".join(seen)

    def set_forces(self, forces: Mapping[str, Any] | ca.SX | Sequence[Any]) -> None:
        """Set the non-contact generalized forces (mapping velocity name -> expression, or a vector)."""
        if isinstance(forces, Mapping):
            extra = [k for k in forces if k not in self.velocity_names]
            if extra:
                raise ModelError(f"forces given for unknown velocity(ies) {', '.join(extra)}")
            forces = ca.vertcat(*[_as_sx(forces.get(n, 0.0)) for n in self.velocity_names])
        elif not isinstance(forces, ca.SX):
            forces = ca.vertcat(*[_as_sx(f) for f in forces])
        if forces.shape != (self.nq, 1):
            raise ModelError(f"forces have shape {forces.shape}, expected ({self.nq}, 1)")
        self.forces = forces

    def add_contact(
        self,
        name: str,
        distance: ca.SX,
        tangent: ca.SX | None = None,
        friction: ca.SX | float | None = None,
    ) -> None:
        """Add a contact with signed distance φ(q) ≥ 0 and optional Coulomb friction."""
        if name in self.contacts:
            raise ModelError(f"contact {name!r} declared twice")
        if friction is not None and not isinstance(friction, ca.SX) and float(friction) < 0:
            raise ModelError(f"contact {name!r}: friction coefficient must be >= 0, found {friction}")
        self.contacts[name] = Contact(name, _as_sx(distance),
                                      None if tangent is None else _as_sx(tangent), friction)

    def label_contact_set(self, active: Sequence[str], label: str) -> None:
        """Name the contact set ``active`` (e.g. ``("foot",)`` -> "stance"; ``()`` -> "flight")."""
        unknown = [c for c in active if c not in self.contacts]
        if unknown:
            raise ModelError(f"contact set label {label!r}: unknown contact(s) {', '.join(unknown)}")
        if not label or not isinstance(label, str):
            raise ModelError(f"contact set {tuple(active)}: expected a non-empty label, found {label!r}")
        self.mode_labels[tuple(c for c in self.contacts if c in active)] = label

    def contact_label(self, active: Sequence[str]) -> str:
        """Return the label of the active contact set (declared, else ``a+b``, else "free")."""
        key = tuple(active)
        return self.mode_labels.get(key, "+".join(key) if key else "free")

    def contact_labels(self, phi: np.ndarray) -> list[str]:
        """Return each column's label, from the distances ``phi`` (contacts × knots)."""
        names = list(self.contacts)
        return [self.contact_label([c for i, c in enumerate(names) if phi[i, k] <= CONTACT_GAP])
                for k in range(phi.shape[1])]

    def bind(self, overrides: Mapping[str, Number] | None = None) -> ContactModel:
        """Return a copy with parameters replaced by numbers."""
        values = self.resolved_params(overrides)
        out = ContactModel(self.name)
        out.__dict__.update(self.__dict__)
        out.param_values = values
        sub = lambda e: None if e is None else self._substitute(e, values)  # noqa: E731
        out.mass = sub(self.mass)
        out.forces = sub(self.forces)
        if self.drawing is not None:  # expression bodies (e.g. a mechanical model's skeleton)
            out.drawing = self.drawing.bound(self.x, sub)
        out.contacts = {}
        for k, c in self.contacts.items():
            mu = c.friction
            if mu is not None:
                mu = float(ca.evalf(sub(_as_sx(mu))))
                if mu < 0:
                    raise ModelError(f"contact {k!r}: friction coefficient must be >= 0, found {mu}")
            out.contacts[k] = Contact(c.name, sub(c.distance), sub(c.tangent), mu)
        out.constraints = [
            PathConstraint(sub(c.expr), c.lo, c.hi, c.modes, c.label) for c in self.constraints
        ]
        return out


