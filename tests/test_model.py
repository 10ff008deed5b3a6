"""Models: declaration checks, binding, and inline == Python module."""

from __future__ import annotations

import numpy as np
import pytest
import yaml
from conftest import converged

import hybridopt
from hybridopt.models import HybridModel, ModelError

ROOT = __import__("pathlib").Path(__file__).parent.parent


def _ball_files(tmp_path, params=None):
    inline = yaml.safe_load((ROOT / "configs" / "ball.yaml").read_text())
    inline.pop("output", None)
    builtin = dict(inline, model="ball")
    if params:
        inline["params"] = builtin["params"] = params
    a, b = tmp_path / "inline.yaml", tmp_path / "builtin.yaml"
    a.write_text(yaml.safe_dump(inline, sort_keys=False))
    b.write_text(yaml.safe_dump(builtin, sort_keys=False))
    return hybridopt.load(a), hybridopt.load(b)


@pytest.mark.solve
@pytest.mark.parametrize("params", [None, {"e": 0.5, "g": 3.7}])
def test_inline_and_python_models_are_the_same(tmp_path, params):
    a, b = _ball_files(tmp_path, params)
    ma, mb = a.model, b.model
    assert ma.state_names == mb.state_names and ma.state_bounds == mb.state_bounds
    assert ma.param_values == mb.param_values
    rng = np.random.default_rng(0)
    for _ in range(5):
        x = rng.normal(size=4)
        fa, fb = ma.dynamics_function("flight")(x, []).full(), mb.dynamics_function("flight")(x, []).full()
        assert np.allclose(fa, fb)
        assert float(ma.guard_function("ground")(x)) == float(mb.guard_function("ground")(x))
        ja = ma.jump_function("flight", "flight")(x).full()
        assert np.allclose(ja, mb.jump_function("flight", "flight")(x).full())
    e = (params or {}).get("e", 0.8)
    assert float(ma.jump_function("flight", "flight")([0, 0, 1, -2])[3]) == pytest.approx(2 * e)
    sa, sb = converged(a.solve(verify=False)), converged(b.solve(verify=False))
    assert sa.summary["objective"] == pytest.approx(sb.summary["objective"], rel=1e-12)


@pytest.mark.unit
def test_declaration_errors():
    m = HybridModel()
    x = m.state("x")
    with pytest.raises(ModelError, match="twice"):
        m.state("x")
    with pytest.raises(ModelError, match="reserved"):
        m.state("t")
    u = m.input("u")
    with pytest.raises(ModelError, match="states and parameters only"):
        m.add_guard("bad", x + u)
    m.add_mode("a", {"x": u})
    with pytest.raises(ModelError, match="missing"):
        m.add_mode("b", {})
    with pytest.raises(ModelError, match="unknown mode"):
        m.add_transition("a", "c")
    with pytest.raises(ModelError, match="unknown parameter"):
        m.bind({"k": 1})


@pytest.mark.unit
def test_unnamed_states_carry_over_through_jumps():
    m = HybridModel()
    x, v = m.state("x"), m.state("v")
    k = m.param("k", 2.0)
    m.add_mode("a", [v, -x])
    m.add_transition("a", "a", jump={"v": -k * v})
    b = m.bind({"k": 3.0})
    assert np.allclose(np.asarray(b.jump_function("a", "a")([1.5, 2.0])).ravel(), [1.5, -6.0])
