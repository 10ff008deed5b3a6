"""Mechanical models: describe a planar robot once, derive every contact set's dynamics and impacts.

Coordinates q (with bounds), velocities q̇ (same order), inputs u, parameters, and

- the mass matrix M(q), given as a matrix or derived from a kinetic energy T(q, q̇) as
  M = ∂²T/∂q̇² (T must be quadratic in q̇);
- a potential V(q) and other generalized forces τ(q, q̇, u) (inputs enter there);
- contacts: a planar point ``position = (x(q), z(q))`` against the ground z = 0 (distance z(q),
  tangent x(q)) or a general ``{distance, tangent}`` pair, each with a friction coefficient μ
  (None: frictionless, no tangential force).

For a set A of active contacts with stacked Jacobian J_A (normal rows, then a tangent row for
each contact with friction) the constrained dynamics are

    M q̈ + C(q, q̇) q̇ + ∇V = τ + J_Aᵀ λ,   J_A q̈ + J̇_A q̇ = 0,

with C from the Christoffel symbols of M (CasADi derivatives, never hand-written),
c_ijk = ½ (∂M_kj/∂q_i + ∂M_ki/∂q_j − ∂M_ij/∂q_k), C_kj = Σ_i c_ijk q̇_i; the dynamics use
its product in the equal form C q̇ = Ṁ q̇ − ½ ∂(q̇ᵀMq̇)/∂q (O(n²) terms). The KKT system
[M −J_Aᵀ; J_A 0][q̈; λ] = [τ − Cq̇ − ∇V; −J̇_A q̇] is solved by its Schur complement
S = J_A M⁻¹ J_Aᵀ: λ = S⁻¹(−J̇_A q̇ − J_A M⁻¹ b), q̈ = M⁻¹(b + J_Aᵀ λ) with b = τ − Cq̇ − ∇V.

An impact onto the contact set B (rows J_B) is the plastic map
[M J_Bᵀ; J_B 0][q̇⁺; −Λ] = [M q̇⁻; r]: q̇⁺ = q̇⁻ + M⁻¹ J_Bᵀ Λ, Λ = S_B⁻¹ (r − J_B q̇⁻), with
r = 0 except on the normal rows of impacting contacts with restitution e, where r = −e J_n q̇⁻
(a bouncing impact takes no tangential impulse). How modes and transitions are built from this
is :mod:`hybridopt.models.mechanical_modes`.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np

from hybridopt.models.symbols import ModelError, Number, PathConstraint, _as_sx, _MechanicalSymbols

#: relative tolerance of the mass matrix's symmetry check at sample points
SYMMETRY_TOL = 1e-9


@dataclass
class MechContact:
    """A contact: signed distance φ(q) ≥ 0, tangent coordinate, friction coefficient (None: none)."""

    name: str
    distance: ca.SX
    tangent: ca.SX | None
    friction: ca.SX | float | None

    @property
    def has_tangent_row(self) -> bool:
        return self.tangent is not None and self.friction is not None


@dataclass
class MechMode:
    """A mode of a mechanical model: its active contacts and optional domain (guard names)."""

    name: str
    contacts: tuple[str, ...]
    domain: tuple[str, ...] | None = None


@dataclass
class MechTransition:
    """``source -> target``: contacts that impact and that release, restitution, relabelling."""

    source: str
    target: str
    impact: tuple[str, ...] = ()
    release: tuple[str, ...] = ()
    restitution: ca.SX | float = 0.0
    relabel: dict[str, ca.SX] = field(default_factory=dict)
    guard: str | None = None


@dataclass
class ContactSolve:
    """The constrained dynamics of one contact set: q̈ and the named contact forces λ."""

    qdd: ca.SX
    forces: dict[str, ca.SX]


@dataclass
class ImpactSolve:
    """An impact map: q̇⁺ and the named impulses Λ (``<contact>.normal`` / ``.tangent``)."""

    v_plus: ca.SX
    impulses: dict[str, ca.SX]


class MechanicalModel(_MechanicalSymbols):
    """Coordinates, velocities, inputs, M(q) or T(q, q̇), V(q), forces, contacts, modes."""

    kind = "mechanical"

    def __init__(self, name: str = "model"):
        super().__init__(name)
        self.mass: ca.SX | None = None
        self.kinetic: ca.SX | None = None
        self.potential: ca.SX = ca.SX(0)
        self.forces: ca.SX | None = None
        self.contacts: dict[str, MechContact] = {}
        self.guards: dict[str, ca.SX] = {}
        self.modes: dict[str, MechMode] = {}
        self.transitions: dict[tuple[str, str], MechTransition] = {}
        self.defs: dict[str, ca.SX] = {}
        #: named points (x(q), z(q)) for drawings; links between them form the skeleton
        self.points: dict[str, tuple[ca.SX, ca.SX]] = {}
        self.links: list[tuple[str, str]] = []
        #: Baumgarte rate α [1/s] of the contact holds: J q̈ + J̇ q̇ = −2α J q̇ − α² φ (normal rows);
        #: 0 keeps the plain acceleration level. On the contact manifold both are the same.
        self.stabilization: float = 0.0
        self._bias: ca.SX | None = None

    # -- declaration -------------------------------------------------------------------------
    def _named_expressions(self) -> dict[str, ca.SX]:
        return self.defs

    def add_def(self, name: str, expr: Any) -> ca.SX:
        """Name an intermediate expression (usable wherever the model's names are)."""
        self._claim(name)
        self.defs[name] = _as_sx(expr)
        return self.defs[name]

    def _check_velocities(self) -> None:
        if len(self.velocity_names) != self.nq:
            raise ModelError(f"expected one velocity per coordinate ({self.nq}), "
                             f"found {len(self.velocity_names)}")

    def _depends(self, expr: ca.SX, allowed: list[ca.SX], what: str, allowed_text: str) -> None:
        ids = {s.element_hash() for s in [*allowed, *self._param_syms]}
        bad = [s.name() for s in ca.symvar(expr) if s.element_hash() not in ids]
        if bad:
            raise ModelError(f"{what} may depend on {allowed_text} and parameters only, "
                             f"found {', '.join(bad)}")

    def set_mass(self, mass: ca.SX | Sequence[Sequence[Any]]) -> None:
        """Set M(q): an nq × nq symmetric matrix of expressions of the coordinates."""
        self._check_velocities()
        if not isinstance(mass, ca.SX):
            rows = list(mass)
            if len(rows) != self.nq or any(len(r) != self.nq for r in rows):
                shape = f"{len(rows)} rows of lengths {[len(r) for r in rows]}"
                raise ModelError(f"mass matrix: expected {self.nq}x{self.nq} (one row and column "
                                 f"per coordinate), found {shape}")
            mass = ca.vertcat(*[ca.horzcat(*[_as_sx(e) for e in r]) for r in rows])
        if mass.shape != (self.nq, self.nq):
            raise ModelError(f"mass matrix has shape {mass.shape}, expected ({self.nq}, {self.nq})")
        self._depends(mass, self._q, "the mass matrix", "coordinates")
        self._check_symmetric(mass)
        self.mass = ca.SX(mass)
        self.kinetic = None
        self._bias = None

    def _check_symmetric(self, mass: ca.SX) -> None:
        """Refuse a mass matrix whose (i, j) and (j, i) entries differ (symbolically, else at samples)."""
        n = self.nq
        pairs = [(i, j) for i in range(n) for j in range(i + 1, n)
                 if not ca.is_equal(mass[i, j], mass[j, i], 20)]
        if not pairs:
            return
        fn = ca.Function("M", [self.q, self.p], [mass])
        rng = np.random.default_rng(0)
        p = np.array([self.param_defaults[k] for k in self.param_names])
        for _ in range(3):
            Mv = np.asarray(fn(rng.uniform(-1.0, 1.0, n), p), float)
            for i, j in pairs:
                if abs(Mv[i, j] - Mv[j, i]) > SYMMETRY_TOL * max(1.0, abs(Mv[i, j])):
                    raise ModelError(f"mass matrix is not symmetric: entry [{i}][{j}] differs from "
                                     f"[{j}][{i}] ({Mv[i, j]:.6g} vs {Mv[j, i]:.6g} at a sample point)")

    def set_kinetic(self, kinetic: Any) -> None:
        """Set the kinetic energy T(q, q̇); M = ∂²T/∂q̇² (T must be quadratic in q̇)."""
        self._check_velocities()
        T = _as_sx(kinetic)
        self._depends(T, self._q + self._v, "the kinetic energy", "coordinates, velocities")
        M = ca.hessian(T, self.v)[0]
        if ca.depends_on(M, self.v):
            raise ModelError("the kinetic energy is not quadratic in the velocities "
                             "(its Hessian in the velocities depends on them)")
        self.kinetic = T
        self.mass = ca.SX(M)
        self._bias = None

    def add_body(self, mass: Any, position: Sequence[Any], inertia: Any = 0.0,
                 angle: Any = None, gravity: Any = None) -> None:
        """Add a rigid body's ½ m |ṗ|² + ½ I θ̇² to T (and m g z to V when ``gravity`` is given).

        ``position`` (x(q), z(q)) is its centre of mass, ``angle`` θ(q) its absolute angle.
        """
        self._check_velocities()
        px, pz = (_as_sx(c) for c in position)
        vx = ca.jtimes(px, self.q, self.v)
        vz = ca.jtimes(pz, self.q, self.v)
        T = 0.5 * _as_sx(mass) * (vx**2 + vz**2)
        if angle is not None:
            T = T + 0.5 * _as_sx(inertia) * ca.jtimes(_as_sx(angle), self.q, self.v) ** 2
        self.set_kinetic(T if self.kinetic is None else self.kinetic + T)
        if gravity is not None:
            self.potential = self.potential + _as_sx(mass) * _as_sx(gravity) * pz
            self._bias = None

    def set_potential(self, potential: Any) -> None:
        """Set V(q) (its gradient enters the dynamics)."""
        V = _as_sx(potential)
        self._depends(V, self._q, "the potential", "coordinates")
        self.potential = V
        self._bias = None

    def set_forces(self, forces: Mapping[str, Any] | Sequence[Any] | ca.SX) -> None:
        """Set the other generalized forces τ(q, q̇, u): a mapping velocity name -> expression."""
        self._check_velocities()
        if isinstance(forces, Mapping):
            extra = [k for k in forces if k not in self.velocity_names]
            if extra:
                raise ModelError(f"forces given for unknown velocity(ies) {', '.join(extra)}; "
                                 f"velocities are: {', '.join(self.velocity_names)}")
            forces = ca.vertcat(*[_as_sx(forces.get(n, 0.0)) for n in self.velocity_names])
        elif not isinstance(forces, ca.SX):
            forces = ca.vertcat(*[_as_sx(f) for f in forces])
        if forces.shape != (self.nq, 1):
            raise ModelError(f"forces have shape {forces.shape}, expected ({self.nq}, 1)")
        self._depends(forces, self._q + self._v + self._u, "the forces",
                      "coordinates, velocities, inputs")
        self.forces = forces
        self._bias = None

    def add_contact(self, name: str, position: Sequence[Any] | None = None, *,
                    distance: Any = None, tangent: Any = None, friction: Any = None) -> None:
        """Add a contact: a planar point ``position = (x(q), z(q))`` against z = 0, or a distance
        φ(q) (and optional tangent coordinate); ``friction`` μ ≥ 0 (None: frictionless)."""
        if not name.isidentifier():
            raise ModelError(f"contact {name!r} is not a valid name (letters, digits, underscore)")
        if name in self.contacts:
            raise ModelError(f"contact {name!r} declared twice")
        if position is not None:
            if distance is not None or tangent is not None:
                raise ModelError(f"contact {name!r}: give a position or a distance/tangent, not both")
            if isinstance(position, ca.SX) and position.numel() == 2:
                position = [position[0], position[1]]
            if isinstance(position, (str, bytes)) or len(position) != 2:
                raise ModelError(f"contact {name!r}: a position is two expressions [x(q), z(q)]")
            tangent, distance = position
        if distance is None:
            raise ModelError(f"contact {name!r}: missing the distance (or a position)")
        d = _as_sx(distance)
        tn = None if tangent is None else _as_sx(tangent)
        for e, what in ((d, "distance"), (tn, "tangent")):
            if e is not None:
                self._depends(e, self._q, f"contact {name!r}: the {what}", "coordinates")
        if friction is not None:
            friction = _as_sx(friction)
            if friction.is_constant() and float(ca.evalf(friction)) < 0:
                raise ModelError(f"contact {name!r}: friction coefficient must be >= 0, "
                                 f"found {float(ca.evalf(friction))}")
            self._depends(friction, [], f"contact {name!r}: the friction coefficient", "nothing")
        self.contacts[name] = MechContact(name, d, tn, friction)

    def add_guard(self, name: str, expr: Any) -> None:
        """Add a guard φ(q, q̇) for a transition's own switching surface or a mode's domain."""
        if name in self.guards or name in self.contacts:
            raise ModelError(f"guard {name!r} declared twice (or named like a contact)")
        e = _as_sx(expr)
        self._depends(e, self._q + self._v, f"guard {name!r}", "coordinates, velocities")
        self.guards[name] = e

    def add_mode(self, name: str, contacts: Sequence[str] = (), domain: Sequence[str] | None = None) -> None:
        """Add the mode whose active contact set is ``contacts``."""
        if name in self.modes:
            raise ModelError(f"mode {name!r} declared twice")
        unknown = [c for c in contacts if c not in self.contacts]
        if unknown:
            raise ModelError(f"mode {name!r}: unknown contact(s) {', '.join(unknown)}; contacts are: "
                             f"{', '.join(self.contacts) or '(none)'}")
        if domain is not None:
            bad = [g for g in domain if g not in self.contacts and g not in self.guards]
            if bad:
                raise ModelError(f"mode {name!r}: domain names unknown guard(s) {', '.join(bad)}")
            domain = tuple(domain)
        self.modes[name] = MechMode(name, tuple(c for c in self.contacts if c in contacts), domain)

    def add_transition(self, source: str, target: str, impact: Sequence[str] = (),
                       release: Sequence[str] = (), restitution: Any = 0.0,
                       relabel: Mapping[str, Any] | None = None, guard: str | None = None) -> None:
        """Add ``source -> target`` through an impact of ``impact`` and a release of ``release``.

        The contact set just after the switch, before any relabelling, is
        (source − release) ∪ impact (impacting contacts with restitution > 0 bounce off and are
        not in it); without ``relabel`` it must be the target's contact set.
        """
        where = f"transition {source}->{target}"
        for m in (source, target):
            if m not in self.modes:
                raise ModelError(f"{where}: unknown mode {m!r}; modes are: {', '.join(self.modes)}")
        if (source, target) in self.transitions:
            raise ModelError(f"{where} declared twice")
        for key, names in (("impact", impact), ("release", release)):
            unknown = [c for c in names if c not in self.contacts]
            if unknown:
                raise ModelError(f"{where}: {key} names unknown contact(s) {', '.join(unknown)}; "
                                 f"contacts are: {', '.join(self.contacts) or '(none)'}")
        src = set(self.modes[source].contacts)
        if set(impact) & (src - set(release)):
            raise ModelError(f"{where}: contact(s) {', '.join(sorted(set(impact) & src))} already "
                             f"active in {source!r} cannot impact")
        if set(release) - src:
            raise ModelError(f"{where}: released contact(s) {', '.join(sorted(set(release) - src))} "
                             f"are not active in {source!r}")
        e = _as_sx(restitution)
        self._depends(e, [], f"{where}: restitution", "nothing")
        bounce = not (e.is_constant() and float(ca.evalf(e)) == 0.0)
        after = (src - set(release)) | (set() if bounce else set(impact))
        want = set(self.modes[target].contacts)
        if relabel:
            if len(after) != len(want):
                raise ModelError(f"{where}: {len(after)} contact(s) active after the switch, but "
                                 f"{target!r} has {len(want)}")
        elif after != want:
            raise ModelError(f"{where}: after the switch the active contacts are "
                             f"[{', '.join(sorted(after))}], but mode {target!r} has "
                             f"[{', '.join(want)}]; list the contacts under impact/release")
        if guard is not None and guard not in self.guards and guard not in self.contacts:
            raise ModelError(f"{where}: unknown guard {guard!r}; guards are: "
                             f"{', '.join([*self.contacts, *self.guards]) or '(none)'}")
        rl = {}
        for k, expr in (relabel or {}).items():
            if k not in self.state_names:
                raise ModelError(f"{where}: relabel of unknown state {k!r}; states are: "
                                 f"{', '.join(self.state_names)}")
            rl[k] = _as_sx(expr)
            self._depends(rl[k], self._q + self._v, f"{where}: relabel of {k!r}",
                          "coordinates, velocities")
        self.transitions[(source, target)] = MechTransition(
            source, target, tuple(impact), tuple(release), e, rl, guard)

    def add_point(self, name: str, position: Sequence[Any]) -> None:
        """Name a point (x(q), z(q)) for the skeleton drawing."""
        px, pz = (_as_sx(c) for c in position)
        self.points[name] = (px, pz)

    def add_link(self, a: str, b: str) -> None:
        """Draw a link between two named points (or contacts with a position)."""
        self.links.append((a, b))

    # -- binding -----------------------------------------------------------------------------
    def bind(self, overrides: Mapping[str, Number] | None = None) -> MechanicalModel:
        """Return a copy with parameters replaced by numbers (defaults merged with overrides)."""
        values = self.resolved_params(overrides)
        out = MechanicalModel(self.name)
        out.__dict__.update(self.__dict__)
        out.param_values = values
        out._bias = None
        sub = lambda e: None if e is None else self._substitute(_as_sx(e), values)  # noqa: E731
        out.mass, out.kinetic = sub(self.mass), sub(self.kinetic)
        out.potential, out.forces = sub(self.potential), sub(self.forces)
        out.contacts = {}
        for k, c in self.contacts.items():
            mu = c.friction
            if mu is not None:
                mu = float(ca.evalf(sub(mu)))
                if mu < 0:
                    raise ModelError(f"contact {k!r}: friction coefficient must be >= 0, found {mu}")
            out.contacts[k] = MechContact(k, sub(c.distance), sub(c.tangent), mu)
        out.guards = {k: sub(g) for k, g in self.guards.items()}
        out.defs = {k: sub(d) for k, d in self.defs.items()}
        out.points = {k: (sub(a), sub(b)) for k, (a, b) in self.points.items()}
        out.transitions = {k: MechTransition(t.source, t.target, t.impact, t.release,
                                             float(ca.evalf(sub(t.restitution))),
                                             {s: sub(e) for s, e in t.relabel.items()}, t.guard)
                           for k, t in self.transitions.items()}
        out.constraints = [PathConstraint(sub(c.expr), c.lo, c.hi, c.modes, c.label)
                           for c in self.constraints]
        return out

    # -- derivations (symbolic; numeric once bound) ------------------------------------------
    def _require_mass(self) -> ca.SX:
        if self.mass is None:
            raise ModelError(f"mechanical model {self.name!r} has no mass matrix (give `mass` or "
                             "`kinetic`)")
        return self.mass

    def mass_matrix(self) -> ca.SX:
        """Return M(q)."""
        return self._require_mass()

    def christoffel(self) -> list[ca.SX]:
        """Return the Christoffel symbols c_ijk = ½(∂M_kj/∂q_i + ∂M_ki/∂q_j − ∂M_ij/∂q_k) as
        matrices Γ_k (entry (i, j)) for k = 0..n-1."""
        M, q, n = self._require_mass(), self.q, self.nq
        D = ca.jacobian(ca.vec(M), q)  # row k + j n, column i: ∂M_kj/∂q_i

        def dM(k: int, j: int, i: int) -> ca.SX:
            return D[k + j * n, i]

        return [ca.vertcat(*[ca.horzcat(*[0.5 * (dM(k, j, i) + dM(k, i, j) - dM(i, j, k))
                                          for j in range(n)]) for i in range(n)])
                for k in range(n)]

    def coriolis_matrix(self) -> ca.SX:
        """Return C(q, q̇) with C_kj = Σ_i c_ijk q̇_i (so Ṁ − 2C is skew-symmetric)."""
        v, n = self.v, self.nq
        gam = self.christoffel()
        return ca.vertcat(*[ca.horzcat(*[ca.dot(gam[k][:, j], v) for j in range(n)]) for k in range(n)])

    def gravity(self) -> ca.SX:
        """Return ∇V(q)."""
        return ca.gradient(self.potential, self.q) if self.nq else ca.SX(0, 1)

    def generalized_forces(self) -> ca.SX:
        """Return τ(q, q̇, u) (zero when none were given)."""
        return self.forces if self.forces is not None else ca.SX.zeros(self.nq, 1)

    def coriolis_vector(self) -> ca.SX:
        """Return C(q, q̇) q̇ = Ṁ q̇ − ½ ∂(q̇ᵀ M q̇)/∂q (the Christoffel form's product, in O(n²) terms)."""
        M, q, v = self._require_mass(), self.q, self.v
        Mv = ca.mtimes(M, v)
        return ca.jtimes(Mv, q, v) - 0.5 * ca.gradient(ca.dot(v, Mv), q)

    def bias(self) -> ca.SX:
        """Return b = τ − C(q, q̇) q̇ − ∇V (the right side of M q̈ = b + Jᵀλ), built once."""
        if self._bias is None:
            self._bias = self.generalized_forces() - self.coriolis_vector() - self.gravity()
        return self._bias

    def energy(self) -> ca.SX:
        """Return ½ q̇ᵀ M q̇ + V."""
        M = self._require_mass()
        return 0.5 * ca.dot(self.v, ca.mtimes(M, self.v)) + self.potential

    def contact_rows(self, names: Sequence[str], normal_only: Sequence[str] = ()) -> tuple[ca.SX, list[str]]:
        """Return the stacked constraint functions (normal: distance; then tangent rows of contacts
        with friction, except those in ``normal_only``) and their force names."""
        rows, labels = [], []
        for c in names:
            rows.append(self.contacts[c].distance)
            labels.append(f"{c}.normal")
        for c in names:
            k = self.contacts[c]
            if k.has_tangent_row and c not in normal_only:
                rows.append(k.tangent)
                labels.append(f"{c}.tangent")
        return (ca.vertcat(*rows) if rows else ca.SX(0, 1)), labels

    def constrained(self, names: Sequence[str]) -> ContactSolve:
        """Return q̈(q, q̇, u) and λ of the contact set ``names`` (the KKT system, via S = J M⁻¹ Jᵀ)."""
        M, q, v = self._require_mass(), self.q, self.v
        b = self.bias()
        phi, labels = self.contact_rows(names)
        if not labels:
            return ContactSolve(ca.solve(M, b), {})
        J = ca.jacobian(phi, q)
        Jdot_v = ca.jtimes(ca.mtimes(J, v), q, v)
        sol = ca.solve(M, ca.horzcat(b, J.T))
        a0, A = sol[:, 0], sol[:, 1:]
        S = ca.mtimes(J, A)
        target = -Jdot_v
        if self.stabilization:
            alpha = float(self.stabilization)
            nn = len(names)  # the normal rows come first; their functions are the distances
            pos = ca.vertcat(phi[:nn], ca.SX.zeros(phi.numel() - nn, 1))
            target = target - 2 * alpha * ca.mtimes(J, v) - alpha**2 * pos
        lam = ca.solve(S, target - ca.mtimes(J, a0))
        return ContactSolve(a0 + ca.mtimes(A, lam), {n: lam[i] for i, n in enumerate(labels)})

    def impact(self, after: Sequence[str], impacting: Sequence[str] = (),
               restitution: float = 0.0) -> ImpactSolve:
        """Return q̇⁺(q, q̇⁻) and the impulses of an impact onto the contact set ``after``.

        Contacts in ``after`` end at zero velocity along their rows (plastic); an impacting
        contact with restitution e > 0 leaves at −e times its normal velocity and is not in
        ``after`` (its tangent takes no impulse).
        """
        M, q, v = self._require_mass(), self.q, self.v
        bounce = [c for c in impacting if c not in after] if restitution else []
        names = [*after, *bounce]
        phi, labels = self.contact_rows(names, normal_only=bounce)
        if not labels:
            return ImpactSolve(v, {})
        J = ca.jacobian(phi, q)
        Jv = ca.mtimes(J, v)
        r = ca.vertcat(*[-restitution * Jv[i] if lab.split(".")[0] in bounce else ca.SX(0)
                         for i, lab in enumerate(labels)])
        A = ca.solve(M, J.T)
        S = ca.mtimes(J, A)
        Lam = ca.solve(S, r - Jv)
        return ImpactSolve(v + ca.mtimes(A, Lam), {n: Lam[i] for i, n in enumerate(labels)})

    def mass_check(self) -> ca.Function:
        """Return M(q) as a Function of the state x = (q, q̇) (bound models)."""
        return ca.Function("M", [self.x], [self._require_mass()])


def check_mass_at(mass_fn: ca.Function, X: np.ndarray, where: str = "the guess") -> str | None:
    """Return a message when M(q) is singular or not positive definite at a column of X, else None."""
    X = np.asarray(X, float)
    if X.size == 0:
        return None
    Ms = np.asarray(mass_fn.map(X.shape[1])(X), float)
    n = Ms.shape[0]
    for k in range(X.shape[1]):
        Mk = Ms[:, k * n:(k + 1) * n]
        if not np.all(np.isfinite(Mk)):
            return f"the mass matrix is not finite at point {k} of {where}"
        eig = np.linalg.eigvalsh(0.5 * (Mk + Mk.T))
        if eig[0] <= 1e-12 * max(1.0, abs(eig[-1])):
            return (f"the mass matrix is singular (or not positive definite) at point {k} of "
                    f"{where}: smallest eigenvalue {eig[0]:.3g}, largest {eig[-1]:.3g}")
    return None


def check_start_point(model: Any, phases: Sequence[Any], source: Any = None) -> None:
    """Raise ModelError when the start point makes a model singular (e.g. M(q) at the guess).

    ``phases`` are the guess's per-phase arrays (``PhaseArrays``); the checks are the model's
    ``guess_checks`` and, for a contact model, the mass matrix's.
    """
    checks = list(getattr(model, "guess_checks", []) or [])
    mass = getattr(model, "mass", None)
    if isinstance(mass, ca.SX) and not checks:
        fn = ca.Function("M", [model.x], [mass])
        checks.append(lambda X, where="the guess": check_mass_at(fn, X, where))
    if not checks:
        return
    X = np.concatenate([ph.state_matrix(list(model.state_names)) for ph in phases], axis=1)
    for check in checks:
        msg = check(X)
        if msg:
            where = f"{source}: " if source else ""
            raise ModelError(f"{where}model {model.name!r}: {msg} (points counted over the knots of "
                             "all phases); fix the model, its parameters or the guess")


__all__ = ["ContactSolve", "ImpactSolve", "MechContact", "MechMode", "MechTransition",
           "MechanicalModel", "check_mass_at", "check_start_point"]
