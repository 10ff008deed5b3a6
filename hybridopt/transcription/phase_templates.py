"""The NLP's derivatives assembled from one template per kind of phase, for Ipopt.

CasADi differentiates an SX NLP as one expression graph: the gradient, the constraint Jacobian
and the Hessian of the Lagrangian cost time in proportion to the whole graph, although phases
that run the same mode over the same grid are the same function of their own variables. Here the
phase rows g_p(z_p) and running cost c_p(z_p), z_p = w[a_p:b_p], are differentiated once per
kind of phase (the transcription's :class:`~hybridopt.transcription.rows.PhaseBlock` key), and
the rest (switches, boundary and periodic rows, terminal cost: g_r(w), c_r(w)) as its own small
graph:

    ∇f = [∇c_1; …; ∇c_P; 0] + ∇c_r,        ∂g/∂w = [blkdiag(∂g_1/∂z_1, …, ∂g_P/∂z_P), 0; ∂g_r/∂w],
    ∇²L = blkdiag(∇²(σ c_p + λ_pᵀ g_p)) + ∇²(σ c_r + λ_rᵀ g_r)        (upper triangles).

Ipopt gets these as ``grad_f``, ``jac_g`` and ``hess_lag`` and an MX NLP that calls the same
templates, so per iteration it evaluates the same SX instructions as before (the templates are
SX Functions); only the differentiation and the Functions' construction are shared.

This holds when phase rows depend on their own variables only: a template whose rows or cost
depend on the phase's start time (a time-dependent cost or constraint) makes the NLP keep
CasADi's own derivatives, as does an NLP in which no two phases are alike (nothing to share).
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from typing import Any

import casadi as ca

from hybridopt.transcription.rows import Rows


@dataclass
class SolverForm:
    """An NLP as Ipopt is given it: MX variables, cost and constraints, and its derivatives."""

    x: ca.MX
    f: ca.MX
    g: ca.MX
    #: nlpsol options: ``grad_f``, ``jac_g``, ``hess_lag``
    functions: dict[str, ca.Function]


@dataclass
class _Template:
    value: ca.Function  # z -> (c, g)
    gradient: ca.Function  # z -> (c, ∇c)
    jacobian: ca.Function  # z -> (g, ∂g/∂z)
    hessian: ca.Function  # z, σ, λ -> triu ∇²(σ c + λᵀ g)


def _template(tr: Any, p: int) -> _Template | None:
    """Return phase ``p``'s template, or None when its rows depend on its start time."""
    block = tr.phase_blocks[p]
    z = ca.SX.sym("z", block.stop - block.start)
    t0 = ca.SX.sym("t0")
    rows = Rows()  # the bounds and indices are the transcription's already; the rows are wanted
    X, U, T = tr._phase_symbols(p, z)
    c = tr._phase_rows(p, rows.add, X, U, T, t0)
    g = rows.g()
    if ca.depends_on(ca.vertcat(c, g), t0):
        return None
    return _Template(*_functions("phase", z, c, g))


def _functions(name: str, z: ca.SX, c: ca.SX, g: ca.SX, *extra: ca.SX) -> list[ca.Function]:
    """Return the value, gradient, Jacobian and Hessian Functions of cost ``c`` and rows ``g``
    in ``z`` (``extra``: further inputs of the value and gradient, not differentiated)."""
    sigma, lam = ca.SX.sym("sigma"), ca.SX.sym("lam", g.numel())
    hess = ca.triu(ca.hessian(sigma * c + ca.dot(lam, g), z)[0])
    return [ca.Function(f"{name}_f", [z, *extra], [c, g]),
            ca.Function(f"{name}_df", [z, *extra], [c, ca.gradient(c, z)]),
            ca.Function(f"{name}_dg", [z], [g, ca.jacobian(g, z)]),
            ca.Function(f"{name}_h", [z, sigma, lam], [hess])]


def solver_form(tr: Any) -> SolverForm | None:
    """Return ``tr``'s NLP with derivatives assembled from phase templates, or None when that
    shares nothing or does not apply (see the module's docstring)."""
    if os.environ.get("HYBRIDOPT_TEMPLATES", "1") == "0":  # benchmarks: CasADi's own, to compare
        return None
    blocks = tr.phase_blocks
    keys = [b.key for b in blocks]
    if len(set(keys)) == len(keys):
        return None
    templates: dict[tuple, _Template] = {}
    for p, key in enumerate(keys):
        if key not in templates:
            t = _template(tr, p)
            if t is None:
                return None
            templates[key] = t

    nw, ng = tr.n_variables, tr.n_constraints
    end, R = blocks[-1].stop, blocks[-1].end
    tiled = all(a.stop == b.start and a.end == b.first for a, b in zip(blocks, blocks[1:]))
    if not tiled or blocks[0].start != 0 or blocks[0].first != 0:
        return None  # the assembly below takes the phases' variables and rows to come first
    s = ca.SX.sym("s")  # the sum of the phases' costs, to which the rest's terms are added
    f_tail = s
    for term in tr.cost_tail:
        f_tail = f_tail + term
    rest = _Template(*_functions("rest", tr.w, f_tail, tr.g[R:], s))

    x, p = ca.MX.sym("x", nw), ca.MX.sym("p", 0)
    lam_f, lam_g = ca.MX.sym("lam_f"), ca.MX.sym("lam_g", ng)
    costs, gs, costs_d, grads, gs_d, jacs, hessians = [], [], [], [], [], [], []
    for b in blocks:
        t = templates[b.key]
        z, lam = x[b.start:b.stop], lam_g[b.first:b.end]
        c, g = t.value(z)
        costs.append(c)
        c, dc = t.gradient(z)
        costs_d.append(c)
        grads.append(dc)
        g1, dg = t.jacobian(z)
        gs.append(g)
        gs_d.append(g1)
        jacs.append(dg)
        hessians.append(t.hessian(z, lam_f, lam))
    f, g_r = rest.value(x, _sum(costs))
    f1, dc_r = rest.gradient(x, _sum(costs_d))
    g_r1, dg_r = rest.jacobian(x)
    pad = nw - end
    g = ca.vertcat(*gs, g_r)
    grad = ca.vertcat(*grads, ca.MX(pad, 1)) + dc_r
    jac = ca.vertcat(ca.diagcat(*jacs, ca.MX(0, pad)), dg_r)
    hess = ca.diagcat(*hessians, ca.MX(pad, pad)) + rest.hessian(x, lam_f, lam_g[R:])
    functions = {
        "grad_f": ca.Function("grad_f", [x, p], [f1, grad], ["x", "p"], ["f", "grad_f_x"]),
        "jac_g": ca.Function("jac_g", [x, p], [ca.vertcat(*gs_d, g_r1), jac], ["x", "p"], ["g", "jac_g_x"]),
        "hess_lag": ca.Function("hess_lag", [x, p, lam_f, lam_g], [hess],
                                ["x", "p", "lam_f", "lam_g"], ["triu_hess_gamma_x_x"]),
    }
    return SolverForm(x, f, g, functions)


def _sum(terms: list[ca.MX]) -> ca.MX:
    out = terms[0]
    for t in terms[1:]:
        out = out + t
    return out
