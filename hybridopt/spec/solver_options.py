"""The ``solver:`` section: the Ipopt options a problem file may set, each with its type and range.

A problem file may tune Ipopt (tolerances, iteration and time limits, the barrier parameter's
strategy, printing, the linear solver among those that load here) but never make it read,
write or load a file: ``hsllib``, ``pardisolib``, ``output_file``, ``option_file_name`` and any
option not listed below are refused. Every value is checked here, before anything runs.
"""

from __future__ import annotations

import math
import subprocess
import sys
from dataclasses import dataclass
from typing import Any

from hybridopt.spec.diagnostics import Report

#: options that name a file or a library Ipopt would open: never from a problem file
FILE_OPTIONS = {
    "hsllib", "pardisolib", "pardiso_msglvl", "output_file", "option_file_name", "file_print_level",
    "file_append", "print_options_documentation", "wsmp_library", "mumps_library",
    "linear_solver_library", "spral_library", "derivative_test_file",
}

#: linear solvers Ipopt knows; which of them load here is probed once
LINEAR_SOLVERS = ("mumps", "spral", "ma27", "ma57", "ma77", "ma86", "ma97", "pardiso")


@dataclass(frozen=True)
class Kind:
    """What one option takes: a number in a range, a whole number, or one of some words."""

    type: str  # "real", "int", "word"
    lo: float = -math.inf
    hi: float = math.inf
    open_lo: bool = False  # lo itself excluded
    open_hi: bool = False  # hi itself excluded
    words: tuple[str, ...] = ()

    def expected(self) -> str:
        if self.type == "word":
            return " or ".join(repr(w) for w in self.words)
        what = "a whole number" if self.type == "int" else "a number"
        if self.type == "int":
            return f"{what} from {int(self.lo)} to {int(self.hi)}"
        if self.lo == -math.inf and self.hi == math.inf:
            return what
        if self.hi == math.inf:
            return f"{what} {'>' if self.open_lo else '>='} {self.lo:g}"
        if self.open_lo or self.open_hi:
            left, right = "(" if self.open_lo else "[", ")" if self.open_hi else "]"
            return f"{what} in {left}{self.lo:g}, {self.hi:g}{right}"
        return f"{what} from {self.lo:g} to {self.hi:g}"


def _real(lo: float = 0.0, hi: float = math.inf, open_lo: bool = True, open_hi: bool = False) -> Kind:
    return Kind("real", lo, hi, open_lo, open_hi)


def _int(lo: int = 0, hi: int = 10**9) -> Kind:
    return Kind("int", lo, hi)


def _words(*words: str) -> Kind:
    return Kind("word", words=words)


YES_NO = _words("yes", "no")

#: every Ipopt option a problem file may set
OPTIONS: dict[str, Kind] = {
    # termination
    "tol": _real(), "dual_inf_tol": _real(), "constr_viol_tol": _real(), "compl_inf_tol": _real(),
    "acceptable_tol": _real(), "acceptable_iter": _int(), "acceptable_dual_inf_tol": _real(),
    "acceptable_constr_viol_tol": _real(), "acceptable_compl_inf_tol": _real(),
    "acceptable_obj_change_tol": _real(0.0, open_lo=False), "diverging_iterates_tol": _real(),
    "max_iter": _int(0, 10**7), "max_cpu_time": _real(), "max_wall_time": _real(),
    "s_max": _real(), "mu_target": _real(0.0, open_lo=False),
    # barrier parameter
    "mu_strategy": _words("monotone", "adaptive"),
    "mu_oracle": _words("probing", "loqo", "quality-function"),
    "mu_init": _real(), "mu_max": _real(), "mu_min": _real(), "mu_max_fact": _real(),
    "barrier_tol_factor": _real(), "mu_linear_decrease_factor": _real(0.0, 1.0, open_hi=True),
    "mu_superlinear_decrease_power": _real(1.0, 2.0, open_hi=True), "adaptive_mu_globalization":
        _words("kkt-error", "obj-constr-filter", "never-monotone-mode"),
    "fixed_mu_oracle": _words("probing", "loqo", "quality-function", "average_compl"),
    "mu_allow_fast_monotone_decrease": YES_NO,
    # initialization and warm start
    "bound_push": _real(), "bound_frac": _real(0.0, 0.5), "slack_bound_push": _real(),
    "slack_bound_frac": _real(0.0, 0.5), "bound_mult_init_val": _real(),
    "constr_mult_init_max": _real(0.0, open_lo=False), "bound_relax_factor": _real(0.0, open_lo=False),
    "honor_original_bounds": YES_NO, "warm_start_init_point": YES_NO,
    "warm_start_bound_push": _real(), "warm_start_bound_frac": _real(0.0, 0.5),
    "warm_start_slack_bound_push": _real(), "warm_start_slack_bound_frac": _real(0.0, 0.5),
    "warm_start_mult_bound_push": _real(), "least_square_init_primal": YES_NO,
    "least_square_init_duals": YES_NO,
    # problem formulation and scaling
    "nlp_scaling_method": _words("none", "gradient-based", "equilibration-based"),
    "nlp_scaling_max_gradient": _real(), "obj_scaling_factor": Kind("real"),
    "fixed_variable_treatment": _words("make_parameter", "make_parameter_nodual", "make_constraint",
                                       "relax_bounds"),
    "nlp_lower_bound_inf": Kind("real", hi=-1e3), "nlp_upper_bound_inf": Kind("real", lo=1e3),
    "check_derivatives_for_naninf": YES_NO, "jac_c_constant": YES_NO, "jac_d_constant": YES_NO,
    "hessian_constant": YES_NO, "expect_infeasible_problem": YES_NO,
    "hessian_approximation": _words("exact", "limited-memory"),
    "limited_memory_max_history": _int(0, 10**4),
    # line search and restoration
    "max_soc": _int(0, 1000), "alpha_for_y": _words("primal", "bound-mult", "min", "max", "full",
                                                    "min-dual-infeas", "safer-min-dual-infeas",
                                                    "primal-and-full", "dual-and-full", "acceptor"),
    "recalc_y": YES_NO, "accept_every_trial_step": YES_NO, "watchdog_shortened_iter_trigger": _int(),
    "start_with_resto": YES_NO,
    "required_infeasibility_reduction": _real(0.0, 1.0, open_lo=False, open_hi=True),
    "max_resto_iter": _int(), "evaluate_orig_obj_at_resto_trial": YES_NO,
    # linear algebra
    "linear_solver": _words(*LINEAR_SOLVERS),
    "linear_system_scaling": _words("none", "mc19", "slack-based"),
    "mumps_pivtol": _real(0.0, 1.0, open_lo=False), "mumps_mem_percent": _int(0, 10**6),
    "max_refinement_steps": _int(0, 1000), "min_refinement_steps": _int(0, 1000),
    # printing (to the terminal only)
    "print_level": _int(0, 12), "sb": YES_NO, "print_user_options": YES_NO,
    "print_timing_statistics": YES_NO, "print_frequency_iter": _int(1, 10**7),
    "print_info_string": YES_NO, "print_advanced_options": YES_NO,
}


_PROBE = """
import sys
import casadi as ca
x = ca.SX.sym("x")
s = ca.nlpsol("probe", "ipopt", {"x": x, "f": x**2}, {"ipopt": {"linear_solver": sys.argv[1],
              "print_level": 0, "sb": "yes", "max_iter": 1}, "print_time": False})
s(x0=1)
print(s.stats().get("return_status"))
"""


def _probe(names: list[str]) -> dict[str, bool]:
    """Probe linear solvers, each in its own interpreter (a missing HSL library can crash one)."""
    procs = {n: subprocess.Popen([sys.executable, "-c", _PROBE, n], stdout=subprocess.PIPE,
                                 stderr=subprocess.DEVNULL, text=True) for n in names}
    out = {}
    for n, p in procs.items():
        try:
            text, _ = p.communicate(timeout=60)
        except subprocess.TimeoutExpired:
            p.kill()
            p.communicate()
            text = ""
        out[n] = p.returncode == 0 and text.strip() not in ("", "Invalid_Option")
    return out


_LOADS: dict[str, bool] = {"mumps": True}  # built into every CasADi


def linear_solver_loads(name: str) -> bool:
    """Return whether Ipopt can factorize with ``name`` here (probed once per process)."""
    if name not in _LOADS:
        _LOADS.update(_probe([name]))
    return _LOADS[name]


def available_linear_solvers() -> list[str]:
    """Return the linear solvers that load in this installation."""
    _LOADS.update(_probe([n for n in LINEAR_SOLVERS if n not in _LOADS]))
    return [n for n in LINEAR_SOLVERS if _LOADS[n]]


def _value(report: Report, path: tuple, name: str, kind: Kind, value: Any) -> Any:
    """Return ``value`` as Ipopt takes it for option ``name``, or record why it is wrong."""
    if kind.type == "word":
        word = ("yes" if value else "no") if isinstance(value, bool) and kind is YES_NO else value
        if not isinstance(word, str) or word not in kind.words:
            report.expected(path, f"{kind.expected()} for {name}", value)
            return None
        return word
    if isinstance(value, str):  # a quoted number is still meant as a number
        try:
            value = float(value) if kind.type == "real" else int(value)
        except ValueError:
            report.expected(path, f"{kind.expected()} for {name}", value)
            return None
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        report.expected(path, f"{kind.expected()} for {name}", value)
        return None
    if kind.type == "int":
        if isinstance(value, float):
            if not (math.isfinite(value) and value == int(value)):
                report.expected(path, f"{kind.expected()} for {name}", value)
                return None
            value = int(value)
    else:
        if isinstance(value, int) and abs(value) > 1e300:
            report.expected(path, f"{kind.expected()} for {name}", value)
            return None
        value = float(value)
        if not math.isfinite(value):
            report.expected(path, f"a finite number for {name}", value)
            return None
    if not (kind.lo < value if kind.open_lo else kind.lo <= value) or \
            not (value < kind.hi if kind.open_hi else value <= kind.hi):
        report.expected(path, f"{kind.expected()} for {name}", value)
        return None
    return value


def check_solver(report: Report, value: Any) -> dict[str, Any]:
    """Return the Ipopt options of a ``solver:`` mapping; record every refused option."""
    out: dict[str, Any] = {}
    if value is None:
        return out
    if not isinstance(value, dict):
        report.expected(("solver",), "a mapping of Ipopt options", value)
        return out
    for name, v in value.items():
        path = ("solver", name)
        if name in FILE_OPTIONS:
            report.error(path, f"{name} names a file or a library for Ipopt to open; a problem file "
                         "may not make the solver read, write or load files")
            continue
        kind = OPTIONS.get(name)
        if kind is None:
            report.error(path, f"{name!r} is not an Ipopt option a problem file may set; allowed: "
                         f"{', '.join(sorted(OPTIONS))}")
            continue
        parsed = _value(report, path, name, kind, v)
        if parsed is None:
            continue
        if name == "linear_solver" and not linear_solver_loads(parsed):
            report.error(path, f"linear solver {parsed!r} is not available in this installation; "
                         f"available: {', '.join(available_linear_solvers()) or '(none)'}")
            continue
        out[name] = parsed
    return out


__all__ = ["FILE_OPTIONS", "OPTIONS", "check_solver", "available_linear_solvers"]
