"""Plot panels: a model's declared plot groups (validated) and the default grouping."""

from __future__ import annotations

import pytest
from hybridopt.problems import brick, hopper, quadrotor

from hybridopt.models import ContactModel, HybridModel, ModelError
from hybridopt.output.groups import panels

pytestmark = pytest.mark.unit


def _model() -> HybridModel:
    m = HybridModel("pend")
    th, w = m.state("th"), m.state("w")
    m.state("e")
    m.state("x")
    v = m.state("v")
    u = m.input("u")
    m.add_mode("swing", {"th": w, "w": u - th, "e": 0, "x": v, "v": u})
    return m


def test_default_panels_come_from_the_dynamics_and_names():
    m = _model()
    got = [(p.title, p.names, p.kind) for p in panels(m.state_names, m.input_names, [], m)]
    # ẋ = v pairs x with v; th pairs with w but is an angle; e (ė = 0) is neither
    assert got == [("positions", ["x"], "states"), ("angles", ["th"], "states"),
                   ("velocities", ["w", "v"], "states"), ("other states", ["e"], "states"),
                   ("inputs", ["u"], "inputs")]


def test_contact_model_coordinates_velocities_and_forces():
    m = brick.build()
    got = [(p.title, p.names) for p in panels(m.state_names, m.input_names,
                                               ["ground.normal", "ground.tangent"], m)]
    assert got == [("positions", ["x", "y"]), ("velocities", ["vx", "vy"]),
                   ("contact forces", ["ground.normal", "ground.tangent"]), ("inputs", ["fx"])]


def test_declared_groups_come_first_and_the_rest_is_grouped_by_default():
    m = hopper.build()
    m.set_plot_groups({"body": ["xb", "zb", "vxb", "vzb"]})
    got = [(p.title, p.names) for p in panels(m.state_names, m.input_names, [], m)]
    assert got == [("body", ["xb", "zb", "vxb", "vzb"]), ("positions", ["xf", "zf"]),
                   ("velocities", ["vxf", "vzf"]), ("inputs", ["F", "tau"])]
    only = panels(m.state_names, m.input_names, [], m, only=["zb", "F"])
    assert [(p.title, p.names) for p in only] == [("body", ["zb"]), ("inputs", ["F"])]


def test_quadrotor_declares_its_groups_and_binding_keeps_them():
    m = quadrotor.build().bind()
    assert list(m.plot_groups) == ["position [m]", "attitude quaternion", "body velocity [m/s]",
                                   "body rates [rad/s]", "rotor inputs"]
    assert sum(len(v) for v in m.plot_groups.values()) == m.nx + m.nu


@pytest.mark.parametrize("groups, message", [
    ({"a": ["xb", "nope"]}, "unknown name 'nope'"),
    ({"a": ["xb"], "b": ["xb"]}, "'xb' is already in group 'a'"),
    ({"a": []}, "non-empty list"),
    ({"a": "xb"}, "non-empty list"),
    ({"": ["xb"]}, "non-empty string"),
    (["xb"], "mapping title -> names"),
])
def test_bad_plot_groups_are_model_errors(groups, message):
    with pytest.raises(ModelError, match=message):
        hopper.build().set_plot_groups(groups)


def test_contact_force_columns_may_be_grouped():
    m: ContactModel = brick.build()
    m.set_plot_groups({"ground": ["ground.normal", "ground.tangent"]})
    assert m.plot_groups == {"ground": ("ground.normal", "ground.tangent")}
