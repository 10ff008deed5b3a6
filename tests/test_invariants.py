"""Held contact guards: the rows the dynamics already imply are left out (``invariants:
algebraic``, the default, or ``once``), and the equality Jacobian at the solution has full row
rank on every shipped hybrid config."""

from __future__ import annotations

from pathlib import Path

import casadi as ca
import numpy as np
import pytest
import yaml
from conftest import converged
from hybridopt.problems import hopper

import hybridopt
from hybridopt.cli import main
from hybridopt.solve.guess import initial_point
from hybridopt.transcription.invariants import Invariants, identically_zero

CONFIGS_DIR = Path(__file__).parent.parent / "configs"
#: the shipped configs the hybrid transcription solves (contact-implicit ones have no contact sets)
CONFIGS = [p for p in sorted(CONFIGS_DIR.glob("*.yaml"))
           if (yaml.safe_load(p.read_text()).get("method") or "hybrid") == "hybrid"]
#: above this many knots a phase the rank is taken on the same file at :data:`COARSE` knots
#: (the rows are the same kinds; a dense SVD of thousands of rows takes a minute on 2 cores)
MAX_KNOTS, COARSE = 20, 10
#: singular values below this fraction of the largest count as zero
RANK_RTOL = 1e-9
#: the configs whose NLP has dependent rows with ``invariants: knots`` (the hopper model's
#: stance, the mechanical hopper's final values): the ones ``once`` changes
HELD = ["hopper", "hopper_gait_track", "hopper_mech", "hopper_track", "hopper_track_lqr"]


@pytest.mark.unit
def test_identically_zero_structural_and_sampled():
    x = ca.SX.sym("x", 2)
    assert identically_zero(ca.SX(0), [x])
    assert identically_zero(ca.sin(x[0]) ** 2 + ca.cos(x[0]) ** 2 - 1, [x])  # only by sampling
    assert not identically_zero(x[0] * 1e-6, [x])
    assert not identically_zero(ca.SX(1e-3), [x])


@pytest.mark.unit
def test_hopper_stance_holds_the_foot_to_second_order():
    """φ = zf: stance keeps ψ = vzf constant (order 2); flight does not keep zf at all."""
    model = hopper.build().bind({})
    inv = Invariants(model)
    stance = inv.held("stance", "foot")
    assert stance.order == 2
    rate = np.asarray(stance.rate(np.arange(8.0)), float).item()
    assert rate == model.state_names.index("vzf")  # ψ(x) = vzf
    assert inv.held("flight", "foot").order == 0
    # landing copies zf (so the switch guard gives φ) and zeroes vzf (so the jump gives ψ)
    assert inv.given_by_switch(stance.phi, "flight", "stance")
    assert inv.given_by_switch(stance.rate, "flight", "stance")
    assert not inv.given_by_switch(stance.rate, "stance", "flight")
    assert inv.constant_state("stance", model.state_names.index("vxf"))
    assert not inv.constant_state("stance", model.state_names.index("xf"))


def _variant(src: Path, tmp_path: Path, invariants: str | None = None, coarse: bool = False,
             edit=None) -> Path:
    """Copy a problem file with ``transcription.invariants`` set (and COARSE knots if asked)."""
    data = yaml.safe_load(src.read_text())
    tr = dict(data.get("transcription") or {})
    if invariants is not None:
        tr["invariants"] = invariants
    if coarse:
        tr["knots"] = COARSE
        data["sequence"] = [_without_knots(e) for e in data["sequence"]]
    data["transcription"] = tr
    data.pop("output", None)
    if edit is not None:
        edit(data)
    path = tmp_path / src.name
    path.write_text(yaml.safe_dump(data))
    return path


@pytest.mark.unit
def test_hopper_nlp_rows_by_rule(tmp_path):
    def load(invariants):
        return hybridopt.load(_variant(CONFIGS_DIR / "hopper.yaml", tmp_path, invariants),
                              out="unused").transcribe()

    def count(tr, label):
        return sum(b - a for n, a, b in tr.constraint_groups if label in n)

    knots, algebraic, once = load("knots"), load("algebraic"), load("once")
    default = hybridopt.load(CONFIGS_DIR / "hopper.yaml", out="unused").transcribe()
    assert default.n_constraints == algebraic.n_constraints
    assert count(knots, "guard foot == 0") == 4 * 21  # 4 stances x 21 knots
    # algebraic: the knot rows stay but where a landing / initial gives them (4) and at the fixed end
    assert count(algebraic, "guard foot == 0") == 4 * 21 - 5
    # ... the zf defects go (4 x 20: the knot rows fix zf), and the first vzf and vxf defects
    # of the last stance (its fixed final vzf, vxf and the landing give them)
    assert count(knots, "defects") - count(algebraic, "defects") == 4 * 20 + 2
    assert np.sum(knots.lbw == knots.ubw) == np.sum(algebraic.lbw == algebraic.ubw)  # fixes kept
    # once: no per-knot foot rows at all (every start is given), the final zf, vxf, vzf left free
    assert not [n for n, _, _ in once.constraint_groups if "guard foot ==" in n]
    assert knots.n_constraints - once.n_constraints == 84
    assert np.sum(knots.lbw == knots.ubw) - np.sum(once.lbw == once.ubw) == 3
    # the algebraic NLP starts Ipopt from zero multipliers, as the redundant one did in effect
    assert algebraic.solver_defaults == {"constr_mult_init_max": 0.0}
    assert knots.solver_defaults == {} and once.solver_defaults == {}
    ball = hybridopt.load(CONFIGS_DIR / "ball.yaml", out="unused").transcribe()
    assert ball.solver_defaults == {}  # nothing left out


@pytest.mark.unit
def test_a_bad_invariants_value_is_exit_2(tmp_path, capsys):
    path = _variant(CONFIGS_DIR / "hopper.yaml", tmp_path, invariants="sometimes")
    assert main(["check", str(path)]) == 2
    err = capsys.readouterr().err
    assert "transcription.invariants" in err and "knots, once" in err and "sometimes" in err


def equality_rank(tr, w: np.ndarray) -> tuple[int, int]:
    """Return (equality rows, rank of their Jacobian in the free variables) at ``w``: the
    system Ipopt factors (fixed variables are parameters to it)."""
    eq = np.flatnonzero(tr.lbg == tr.ubg)
    free = np.flatnonzero(tr.lbw < tr.ubw)
    J = ca.Function("J", [tr.w], [ca.jacobian(tr.g, tr.w)])(w).full()[np.ix_(eq, free)]
    s = np.linalg.svd(J, compute_uv=False)
    return len(eq), int(np.sum(s > RANK_RTOL * s[0])) if s.size else 0


def _max_knots(data: dict) -> int:
    def walk(entries):
        for e in entries:
            yield e.get("knots", 0)
            yield from walk(e.get("phases", []))
    return max([(data.get("transcription") or {}).get("knots", 0), *walk(data["sequence"])])


def _without_knots(entry: dict) -> dict:
    entry = {k: v for k, v in entry.items() if k != "knots"}
    if "phases" in entry:
        entry["phases"] = [_without_knots(e) for e in entry["phases"]]
    return entry


def _solved_rank(path: Path, tmp_path: Path, invariants: str) -> tuple[int, int]:
    coarse = _max_knots(yaml.safe_load(path.read_text())) > MAX_KNOTS
    problem = hybridopt.load(_variant(path, tmp_path, invariants, coarse), out=str(tmp_path / "out"))
    tr = problem.transcribe()
    outcome = problem.strategy().run(tr, initial_point(problem, tr), problem.solver, verbose=False)
    assert outcome.success, outcome.status
    return equality_rank(tr, outcome.w)


RANK_CASES = [(p, "algebraic") for p in CONFIGS] + [(p, "once") for p in CONFIGS if p.stem in HELD]


@pytest.mark.solve
@pytest.mark.parametrize("path, invariants", RANK_CASES, ids=[f"{p.stem}-{i}" for p, i in RANK_CASES])
def test_equality_jacobian_has_full_row_rank_at_the_solution(path, invariants, tmp_path):
    rows, rank = _solved_rank(path, tmp_path, invariants)
    assert rank == rows, f"{rows - rank} dependent equality rows"


@pytest.mark.solve
def test_the_default_hopper_nlp_has_the_dependent_rows(tmp_path):
    """The rank test can fail: with the guard at every knot the hopper has 87 dependent rows
    (4 stances × 21 knots, and the 3 final values the last stance implies)."""
    rows, rank = _solved_rank(CONFIGS_DIR / "hopper.yaml", tmp_path, "knots")
    assert rows - rank == 87


@pytest.mark.solve
@pytest.mark.parametrize("scheme, knots", [("trapezoidal", 20), ("hermite-simpson", 6)])
def test_the_left_out_rows_hold_at_the_solution(scheme, knots, tmp_path):
    """With the zf defects of every stance left out, the solution still has the foot planted:
    zf = 0 and vzf = vxf = 0 at every point of every stance, and the left-out rows hold (the
    measured defects cover every state), so they were implied, not lost. (Leaving out the vzf
    defects instead computes vzf from the knot rows through a division by h: at 6
    Hermite–Simpson knots that put 8e-7 into the left-out rows.)"""
    def edit(data):
        data["transcription"] = {**data["transcription"], "scheme": scheme, "knots": knots}
    path = _variant(CONFIGS_DIR / "hopper.yaml", tmp_path, edit=edit)
    solution = converged(hybridopt.load(path, out=str(tmp_path / "out")).solve(verify=False))
    stances = [ph for ph in solution.phases if ph.mode == "stance"]
    assert len(stances) == 4
    for ph in stances:
        for name in ("zf", "vzf", "vxf"):
            assert np.max(np.abs(ph.states[name])) < 1e-8, (ph.index, name)
    assert solution.summary["residuals"]["max_defect"] < 1e-9


@pytest.mark.solve
@pytest.mark.parametrize("invariants", ["algebraic", "once"])
def test_start_rows_kept_when_nothing_gives_them(invariants, tmp_path):
    """A stance start with the foot's height and vertical speed left free gets the φ and ψ rows
    at the start, and the solution still keeps the foot on the ground at every knot."""
    def edit(data):
        data["initial"] = {k: v for k, v in data["initial"].items() if k not in ("zf", "vzf")}
        data.pop("tracking", None)
    problem = hybridopt.load(_variant(CONFIGS_DIR / "hopper_gait_track.yaml", tmp_path, invariants,
                                      edit=edit), out=str(tmp_path / "out"))
    labels = [g[0] for g in problem.transcribe().constraint_groups]
    assert "phase 0 (stance) guard foot rate == 0 at the start" in labels
    if invariants == "once":
        assert "phase 0 (stance) guard foot == 0 at the start" in labels
    else:  # the knot rows stay, the first one included (nothing gives it)
        tr = problem.transcribe()
        (_, a, b), = [g for g in tr.constraint_groups if g[0] == "phase 0 (stance) guard foot == 0"]
        assert b - a == 21
    solution = converged(problem.solve(verify=False))
    zf = solution.phases[0].states["zf"]
    assert np.max(np.abs(zf)) < 1e-8


@pytest.mark.solve
def test_radau_full_rank_and_the_left_out_rows_hold(tmp_path):
    """Radau's last block (the end point's collocation row) is the one left out: full row rank,
    and the solution keeps every defect (no shipped config with a held guard uses radau)."""
    def edit(data):
        data["transcription"] = {**data["transcription"], "scheme": "radau", "degree": 3, "knots": 6}
    path = _variant(CONFIGS_DIR / "hopper.yaml", tmp_path, edit=edit)
    rows, rank = _solved_rank(path, tmp_path, "algebraic")
    assert rank == rows
    solution = converged(hybridopt.load(path, out=str(tmp_path / "out")).solve(verify=False))
    assert solution.summary["residuals"]["max_defect"] < 1e-9


@pytest.mark.unit
def test_sample_points_fill_the_box_in_every_coordinate():
    from hybridopt.transcription.invariants import sample_points

    x, u = sample_points([3, 2], 12)
    assert x.shape == (3, 12) and u.shape == (2, 12)
    both = np.vstack([x, u])
    assert np.all(np.abs(both) <= 2.0) and len(np.unique(both.round(12))) == both.size
    # each coordinate reaches both halves of [-2, 2] (a low-discrepancy sequence, not a grid line)
    assert np.all((both > 0.5).any(axis=1)) and np.all((both < -0.5).any(axis=1))
    assert np.array_equal(sample_points([3, 2], 12)[0], x)  # deterministic
