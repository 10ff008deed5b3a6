"""The derivatives of a phase whose dynamics are expensive: the chain rule through its points.

A phase's rows and cost are g(z) = G(z, F(z)) and c(z), where F = [f(x_j, u_j)]_j are the
dynamics' values at its M points and G is the rest of the rows' graph (the scheme's defects,
guards, path constraints), cheap next to f when f is a mechanical model's mass-matrix solve.
Differentiating g as one SX graph differentiates M copies of f; here f is differentiated once
(∂f/∂(x, u) and ∇²(μᵀf) per point, mapped over the points) and only G as a whole graph, with
F as its own symbols:

    ∂g/∂z = G_z + G_F J,                       J = ∂F/∂z (block j: ∂f/∂(x_j, u_j)),
    ∇²(σc + λᵀg) = K_zz + K_zF J + Jᵀ K_Fz + Jᵀ K_FF J + Σ_j ∇²_{(x_j, u_j)}(μ_jᵀ f(x_j, u_j)),

with K = σ c + λᵀ G and μ = ∂K/∂F. The value and the cost's gradient are the phase's own
graphs (f inline), so g, f and ∇f are what CasADi's own derivatives evaluate; the Jacobian and
Hessian agree with them to round-off.
"""

from __future__ import annotations

from typing import Any

import casadi as ca
import numpy as np

from hybridopt.transcription.rows import Rows

#: a mode's dynamics of at least this many SX instructions is differentiated at the points
HEAVY_DYNAMICS = 400


def heavy(tr: Any, p: int) -> bool:
    """Return whether phase ``p``'s dynamics are expensive enough to differentiate at its points."""
    return tr.model.dynamics_function(tr.phases[p].mode).n_instructions() >= HEAVY_DYNAMICS


def point_template(tr: Any, p: int) -> tuple[ca.Function, ...] | None:
    """Return phase ``p``'s value, gradient, Jacobian and Hessian Functions (of z; the Hessian's
    upper triangle) by the chain rule through its points, or None where it does not apply (rows
    that depend on the phase's start time, path constraints that depend on time, a cost that
    depends on F)."""
    model, ph, lay, b = tr.model, tr.phases[p], tr.layouts[p], tr.phase_blocks[p]
    nx, nu, M, nz, s = model.nx, model.nu, lay.points, b.stop - b.start, tr.scheme.stride
    z, t0 = ca.SX.sym("z", nz), ca.SX.sym("t0")
    X, U, T = tr._phase_symbols(p, z)
    xs, us, ts = ca.SX.sym("x", nx), ca.SX.sym("u", nu), ca.SX.sym("t")
    # the point functions: the dynamics at every point, the path constraints at every knot
    pieces = [(model.dynamics_function(ph.mode), list(range(M)))]
    cons = model.constraints_for(ph.mode, tr.constraints)
    if cons:
        cf = model.path_function(cons)[0]
        if ca.depends_on(cf(xs, us, ts), ts):
            return None
        pieces.append((ca.Function("path", [xs, us], [cf(xs, us, 0.0)]), list(range(0, M, s))))
    syms = [ca.SX.sym(f"V{i}", fn.size1_out(0), len(at)) for i, (fn, at) in enumerate(pieces)]
    rows = Rows()
    c = tr._phase_rows(p, rows.add, X, U, T, t0, F=syms[0], path=syms[1] if cons else None)
    G = rows.g()
    V = ca.vertcat(*[ca.vec(v) for v in syms])
    if ca.depends_on(ca.vertcat(c, G), t0) or ca.depends_on(c, V):
        return None
    # the phase's own graph, as the NLP has it (its rows depend on nothing outside z: no t0)
    z_own, c_own, g_own = tr.w[b.start:b.stop], tr.phase_costs[p], tr.g[b.first:b.end]

    # each point function once: ∂v/∂(x, u) and ∇²(μᵀv), their nonzeros as columns; J and
    # Σ_j ∇²(μ_jᵀ v_j) in z with those entries as symbols (the points' values, given at a call)
    xo, uo = lay.x.start - b.start, lay.u.start - b.start
    xu = ca.vertcat(xs, us)
    jac_fns, hess_fns, PJs, PHs = [], [], [], []
    rows_J, cols_J, vals_J = [], [], []
    HV = ca.SX(nz, nz)  # a sum over the pieces: the dynamics and the path meet at the knots
    offset = 0
    for i, (fn, at) in enumerate(pieces):
        m = fn.size1_out(0)
        v = fn(xs, us)
        mus = ca.SX.sym("mu", m)
        Jp, Hp = ca.jacobian(v, xu), ca.hessian(ca.dot(mus, v), xu)[0]
        jac_fns.append(ca.Function(f"point_jac{i}", [xs, us], [_nonzeros(Jp)]))
        hess_fns.append(ca.Function(f"point_hess{i}", [xs, us, mus], [_nonzeros(Hp)]))
        PJ, PH = ca.SX.sym(f"PJ{i}", Jp.nnz(), len(at)), ca.SX.sym(f"PH{i}", Hp.nnz(), len(at))
        PJs.append(PJ)
        PHs.append(PH)
        # point n's (x, u) in z, and each nonzero's row and column there: in vec(PJ)'s order
        pts = np.asarray(at)[:, None]
        where = np.hstack([xo + pts * nx + np.arange(nx), uo + pts * nu + np.arange(nu)])  # (n, nx+nu)
        jr, jc = (np.asarray(a, int) for a in Jp.sparsity().get_triplet())
        hr, hc = (np.asarray(a, int) for a in Hp.sparsity().get_triplet())
        n = np.arange(len(at))[:, None]
        rows_J.append((offset + n * m + jr[None, :]).ravel())
        cols_J.append(where[:, jc].ravel())
        vals_J.append(ca.vec(PJ))
        if Hp.nnz():
            HV = HV + ca.SX.triplet(where[:, hr].ravel().tolist(), where[:, hc].ravel().tolist(),
                                    ca.vec(PH), nz, nz)
        offset += m * len(at)
    if any(r.size for r in rows_J):
        JV = ca.SX.triplet(np.concatenate(rows_J).tolist(), np.concatenate(cols_J).tolist(),
                           ca.vertcat(*vals_J), V.numel(), nz)
    else:
        JV = ca.SX(V.numel(), nz)

    # the rest's graph differentiated whole, the points' values its own symbols
    sigma, lam = ca.SX.sym("sigma"), ca.SX.sym("lam", G.numel())
    jac = ca.jacobian(G, z) + ca.mtimes(ca.jacobian(G, V), JV)
    K = sigma * c + ca.dot(lam, G)
    Kz = ca.gradient(K, z)
    A = ca.mtimes(ca.jacobian(Kz, V), JV)
    hess = ca.jacobian(Kz, z) + A + A.T + ca.mtimes(JV.T, ca.mtimes(ca.hessian(K, V)[0], JV)) + HV
    mu = ca.gradient(K, V)
    mus_out, offset = [], 0
    for v in syms:
        n = v.numel()
        mus_out.append(ca.reshape(mu[offset:offset + n], v.size1(), v.size2()))
        offset += n
    outer_jac = ca.Function("phase_outer_dg", [z, *syms, *PJs], [jac])
    outer_mu = ca.Function("phase_outer_mu", [z, *syms, lam, sigma], mus_out)
    outer_hess = ca.Function("phase_outer_h", [z, *syms, *PJs, *PHs, sigma, lam], [ca.triu(hess)])

    # the points' values by mapped calls, in MX
    value = ca.Function("phase_f", [z_own], [c_own, g_own])
    gradient = ca.Function("phase_df", [z_own], [c_own, ca.gradient(c_own, z_own)])
    zm, sm, lm = ca.MX.sym("z", nz), ca.MX.sym("sigma"), ca.MX.sym("lam", G.numel())
    Xm = ca.reshape(zm[xo:xo + nx * M], nx, M)
    Um = ca.reshape(zm[uo:uo + nu * M], nu, M)
    args = [(Xm[:, _columns(at)], Um[:, _columns(at)]) for _, at in pieces]
    Vm = [fn.map(len(at))(*a) for (fn, at), a in zip(pieces, args)]
    PJm = [f.map(len(at))(*a) for f, (_, at), a in zip(jac_fns, pieces, args)]
    mum = outer_mu(zm, *Vm, lm, sm)
    mum = [mum] if len(pieces) == 1 else list(mum)
    PHm = [f.map(len(at))(*a, mu) for f, (_, at), a, mu in zip(hess_fns, pieces, args, mum)]
    jacobian = ca.Function("phase_dg", [zm], [value(zm)[1], outer_jac(zm, *Vm, *PJm)])
    hessian = ca.Function("phase_h", [zm, sm, lm], [outer_hess(zm, *Vm, *PJm, *PHm, sm, lm)])
    return value, gradient, jacobian, hessian


def _columns(at: list[int]) -> slice:
    """Return the points ``at`` (evenly spaced, from 0) as a slice."""
    return slice(at[0], at[-1] + 1, at[1] - at[0] if len(at) > 1 else 1)


def _nonzeros(A: ca.SX) -> ca.SX:
    """Return the nonzeros of ``A`` as a column (in its sparsity's order)."""
    return ca.vertcat(*A.nonzeros()) if A.nnz() else ca.SX(0, 1)
