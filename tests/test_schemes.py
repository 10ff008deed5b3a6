"""Schemes alone, and their orders of accuracy observed through full solves."""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import converged

from hybridopt.transcription.schemes import make_scheme, point_blocks


@pytest.mark.unit
def test_quadrature_weights_sum_to_one():
    for name in ("trapezoidal", "hermite-simpson", "radau"):
        s = make_scheme(name, 3)
        assert abs(s.weights.sum() - 1.0) < 1e-12


@pytest.mark.unit
@pytest.mark.parametrize("degree", [1, 2, 3, 4])
def test_radau_defects_vanish_on_polynomials_of_its_degree(degree):
    s = make_scheme("radau", degree)
    h = 0.7
    t = h * s.tau
    x = (1 + t) ** degree  # degree-d polynomial: collocation is exact
    f = degree * (1 + t) ** (degree - 1)
    d = s.defects(h, [np.array([[xi]]) for xi in x], [np.array([[fi]]) for fi in f])
    assert max(float(np.max(np.abs(v))) for v in d) < 1e-12


@pytest.mark.unit
def test_hermite_simpson_defects_vanish_on_cubics_only():
    s = make_scheme("hermite-simpson")
    h = 0.5
    t = h * s.tau
    for p, exact in ((3, True), (4, False)):
        x, f = t**p, p * t ** (p - 1)
        d = s.defects(h, [np.array([[v]]) for v in x], [np.array([[v]]) for v in f])
        assert (max(float(np.max(np.abs(v))) for v in d) < 1e-14) == exact


@pytest.mark.unit
def test_point_blocks_split_intervals():
    A = np.arange(7)[None, :]
    blocks = point_blocks(A, 2, 3)
    assert [b.tolist() for b in blocks] == [[[0, 2, 4]], [[1, 3, 5]], [[2, 4, 6]]]


@pytest.mark.solve
@pytest.mark.parametrize("scheme,order", [("trapezoidal", 2), ("hermite-simpson", 4), ("radau", 5)])
def test_observed_convergence_order(solve_variant, scheme, order):
    # x' = u, min ∫(x² + u²), x(0) = 1 on [0, 1]: J* = tanh(1) (Riccati P = tanh(T - t))
    errors = []
    for n in (5, 10, 20):
        sol = solve_variant("lq_decay", scheme, n)
        converged(sol)
        errors.append(abs(sol.summary["objective"] - math.tanh(1)))
    observed = [math.log2(a / b) for a, b in zip(errors[:-1], errors[1:])]
    assert all(abs(o - order) < 0.35 for o in observed), observed
