"""The simulators' buffered CasADi calls give what ``Function.__call__`` gives, bit for bit."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from hybridopt.simulation.buffered import Buffered

pytestmark = pytest.mark.unit


def test_vector_matrix_and_sparse_outputs_are_the_calls_values():
    """Inputs column-major, a sparse Jacobian densified, a matrix output reshaped."""
    x, U = ca.SX.sym("x", 3), ca.SX.sym("U", 2, 3)
    f = ca.Function("f", [x, U], [ca.sin(x) * U[0, 2], ca.jacobian(ca.vertcat(x[0] ** 2, 3 * x[2]), x),
                                  ca.mtimes(U, ca.diag(x))])
    b = Buffered(f)
    rng = np.random.default_rng(3)
    for _ in range(3):  # reused buffers: each call sees its own arguments
        xv, Uv = rng.normal(size=3), rng.normal(size=(2, 3))
        ref = [np.array(o) for o in f(xv, Uv)]
        out = b(xv, Uv)
        assert out[0].shape == (3,) and np.array_equal(out[0], ref[0].ravel())
        assert out[1].shape == (2, 3) and np.array_equal(out[1], ref[1])  # zeros where structural
        assert np.array_equal(out[2], ref[2])
        assert np.array_equal(b.first(xv, Uv), ref[0].ravel())
    first = b.first(xv, Uv)
    b.first(xv + 1.0, Uv)
    assert np.array_equal(first, ref[0].ravel())  # results are copies, not views of the buffer


def test_a_failed_evaluation_raises():
    """An ill-posed QP inside the Function (lower bound above upper) raises, as a call does."""
    qp = ca.conic("q", "qpoases", {"h": ca.Sparsity.dense(1, 1), "a": ca.Sparsity.dense(1, 1)},
                  {"printLevel": "none", "error_on_fail": True})
    a = ca.MX.sym("a")
    b = Buffered(ca.Function("F", [a], [qp(h=1, g=0, a=1, lba=a, uba=1.0)["x"]]))
    assert b.first(0.5)[0] == pytest.approx(0.5, abs=1e-12)  # min x² s.t. 0.5 <= x <= 1
    with pytest.raises(RuntimeError, match="F"):
        b.first(2.0)
