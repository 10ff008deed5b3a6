"""The ``tracking:`` section of a problem file: what ``hybridopt track`` simulates, checked.

```yaml
tracking:
  reference: trajectory        # or hover (then `hover:` gives the fixed point)
  hover: {x: 0, y: 0, z: 1, attitude: {yaw: 0}}
  perturb: {x: 0.06, y: -0.08, attitude: {roll: 10}}   # added to the reference start
  Q: {x: 100, y: 100, z: 100, attitude: 20}    # weights on the reduced error (others 1)
  R: 1                         # number, or input name -> weight
  Qf: null                     # terminal weights; default the DARE solution at the end
  duration: 5                  # closed-loop time [s]; default trajectory + 2 s, or 5 s
  dt: 0.01                     # control period [s] (zero-order hold)
  substeps: 10                 # RK4 steps per control period in the simulation
  noise: {std: 0.02, seed: 0}  # optional Gaussian input noise (or a number: the std)
  attitude_map: rodrigues      # 3-parameter attitude error: rodrigues, mrp, axis-angle
  quaternions: {attitude: [qw, qx, qy, qz]}    # only for models that do not declare them
  cycles: 1                    # multi-phase with `periodic:`: track the solved cycle repeated
  saltation: true              # multi-phase: map the cost-to-go through each switch with the
                               # saltation matrix (false: the naive jump Jacobian D_xg)
```

Quaternion groups (``attitude`` for the quadrotor) take rotations ``{roll, pitch, yaw}`` in
degrees (Z-Y-X, applied in the body frame) in ``perturb`` and ``hover``, and one weight for
their three attitude-error components in ``Q``/``Qf``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from hybridopt.control import quaternion as qt
from hybridopt.spec.diagnostics import Report, check_int, check_mapping, check_names, check_number, is_number

KEYS = {"reference", "hover", "perturb", "Q", "R", "Qf", "duration", "dt", "substeps", "noise",
        "attitude_map", "quaternions", "saltation", "cycles"}
REFERENCES = ("trajectory", "hover")
ROTATION_KEYS = {"roll", "pitch", "yaw"}


@dataclass
class TrackingSpec:
    """A checked ``tracking:`` section (names resolved against the model)."""

    reference: str = "trajectory"
    hover: dict[str, Any] = field(default_factory=dict)
    perturb: dict[str, Any] = field(default_factory=dict)
    Q: float | dict[str, float] = 1.0
    R: float | dict[str, float] = 1.0
    Qf: float | dict[str, float] | None = None
    duration: float | None = None
    dt: float = 0.01
    substeps: int = 10
    noise_std: float = 0.0
    noise_seed: int = 0
    attitude_map: str = "rodrigues"
    quaternions: dict[str, tuple[str, str, str, str]] = field(default_factory=dict)
    saltation: bool = True
    cycles: int = 1


def _rotation(report: Report, path: tuple, value: Any) -> dict[str, float] | None:
    if check_mapping(report, path, value, ROTATION_KEYS) is None:
        return None
    out = {}
    for k in ROTATION_KEYS & set(value):
        v = check_number(report, path + (k,), value[k])
        if v is not None:
            out[k] = v
    return out


def _state_values(report: Report, path: tuple, value: Any, plain: list[str], groups: list[str]
                  ) -> dict[str, Any]:
    """Parse state -> number and quaternion group -> {roll, pitch, yaw} (degrees)."""
    out: dict[str, Any] = {}
    if value is None or check_mapping(report, path, value) is None:
        return out
    for k, v in value.items():
        if k in groups:
            rot = _rotation(report, path + (k,), v)
            if rot is not None:
                out[k] = rot
        elif k in plain:
            num = check_number(report, path + (k,), v)
            if num is not None:
                out[k] = num
        else:
            report.error(path + (k,), f"unknown state {k!r}; expected one of {', '.join(plain + groups)}"
                         + (" (a quaternion is set as a whole through its group name, in degrees)"
                            if groups else ""))
    return out


def _weights(report: Report, path: tuple, value: Any, names: list[str]) -> float | dict | None:
    if is_number(value):
        return check_number(report, path, value, nonnegative=True)
    if check_mapping(report, path, value) is None:
        return None
    out = {}
    for k, v in value.items():
        if k not in names:
            report.error(path + (k,), f"unknown name {k!r} for a weight; expected one of {', '.join(names)}"
                         " (a quaternion's 3 attitude errors share the weight of its group name)")
            continue
        w = check_number(report, path + (k,), v, nonnegative=True)
        if w is not None:
            out[k] = w
    return out


def _quaternions(report: Report, value: Any, states: list[str]) -> dict[str, tuple]:
    path = ("tracking", "quaternions")
    out: dict[str, tuple] = {}
    if check_mapping(report, path, value) is None:
        return out
    for group, comps in value.items():
        names = check_names(report, path + (group,), comps)
        if names is None:
            continue
        if len(names) != 4:
            report.expected(path + (group,), "4 state names [w, x, y, z]", comps)
            continue
        bad = [n for n in names if n not in states]
        if bad:
            report.error(path + (group,),
                         f"unknown state(s) {', '.join(bad)}; states are: {', '.join(states)}")
            continue
        if group in states:
            report.error(path + (group,), f"group name {group!r} is already a state name")
            continue
        out[group] = tuple(names)
    return out


def check_tracking(report: Report, value: Any, model: Any) -> TrackingSpec | None:
    """Check the ``tracking:`` section against the model; record every error in ``report``."""
    root = ("tracking",)
    if check_mapping(report, root, value, KEYS) is None:
        return None
    spec = TrackingSpec()
    if not hasattr(model, "modes"):
        report.error(root, "tracking needs a hybrid model (states and modes), not a contact model")
        return None
    states, inputs = list(model.state_names), list(model.input_names)
    if "quaternions" in value:
        spec.quaternions = _quaternions(report, value["quaternions"], states)
    else:
        spec.quaternions = dict(model.quaternions)
    groups = list(spec.quaternions)
    in_quat = {c for comps in spec.quaternions.values() for c in comps}
    plain = [s for s in states if s not in in_quat]

    ref = value.get("reference", "trajectory")
    if ref not in REFERENCES:
        report.expected(root + ("reference",), "'trajectory' or 'hover'", ref)
    else:
        spec.reference = ref
    if "hover" in value and spec.reference != "hover":
        report.error(root + ("hover",), "'hover' gives the fixed point of `reference: hover`; "
                     "this section tracks the trajectory")
    spec.hover = _state_values(report, root + ("hover",), value.get("hover"), plain, groups)
    spec.perturb = _state_values(report, root + ("perturb",), value.get("perturb"), plain, groups)
    spec.Q = _weights(report, root + ("Q",), value.get("Q", 1.0), plain + groups)
    spec.R = _weights(report, root + ("R",), value.get("R", 1.0), inputs)
    if isinstance(spec.R, float) and spec.R <= 0:
        report.expected(root + ("R",), "a positive number (R must be positive definite)", value.get("R"))
    if isinstance(spec.R, dict):
        for k, w in spec.R.items():
            if w <= 0:
                report.expected(root + ("R", k), "a positive number (R must be positive definite)", w)
    if value.get("Qf") is not None:
        spec.Qf = _weights(report, root + ("Qf",), value["Qf"], plain + groups)
    if "duration" in value:
        spec.duration = check_number(report, root + ("duration",), value["duration"], positive=True)
    if "dt" in value:
        dt = check_number(report, root + ("dt",), value["dt"], positive=True)
        if dt is not None and dt > 1.0:
            report.expected(root + ("dt",), "a control period of at most 1 s", value["dt"])
        spec.dt = dt or spec.dt
    if "substeps" in value:
        spec.substeps = check_int(report, root + ("substeps",), value["substeps"], 1, 1000) or spec.substeps
    if "noise" in value:
        noise = value["noise"]
        if is_number(noise):
            spec.noise_std = check_number(report, root + ("noise",), noise, nonnegative=True) or 0.0
        elif check_mapping(report, root + ("noise",), noise, {"std", "seed"}) is not None:
            spec.noise_std = check_number(report, root + ("noise", "std"), noise.get("std", 0.0),
                                          nonnegative=True) or 0.0
            spec.noise_seed = check_int(report, root + ("noise", "seed"), noise.get("seed", 0),
                                        0, 2**31 - 1) or 0
    if "saltation" in value:
        if isinstance(value["saltation"], bool):
            spec.saltation = value["saltation"]
        else:
            report.expected(root + ("saltation",), "true (saltation matrices) or false (the naive jump "
                            "Jacobian)", value["saltation"])
    if "cycles" in value:
        spec.cycles = check_int(report, root + ("cycles",), value["cycles"], 1, 1000) or spec.cycles
    if "attitude_map" in value:
        if value["attitude_map"] not in qt.MAPS:
            report.expected(root + ("attitude_map",), f"one of {', '.join(qt.MAPS)}", value["attitude_map"])
        else:
            spec.attitude_map = value["attitude_map"]
    return spec
