"""Shared helpers (solve a problem file, optionally with another scheme or knot count) and the
suite's rules, enforced here so they cannot rot:

- every test carries exactly one tier marker, ``unit`` (no Ipopt solve) or ``solve``; ``slow``
  goes with ``solve`` only. A ``unit`` test that builds an iterating Ipopt solver through
  ``casadi.nlpsol`` (in setup or in its body) fails, even if the code under test swallows the error;
- with ``CI=true`` any skipped test makes the session fail (CI runs everything);
- ``HYBRIDOPT_TEST_MAX_ITER=N`` caps Ipopt's ``max_iter`` at N for every solve, to show that a
  broken convergence makes the solving tests fail rather than skip.
"""

from __future__ import annotations

import os
from pathlib import Path

import casadi as ca
import pytest
import yaml

import hybridopt

pytest_plugins = ["pytester"]

DATA = Path(__file__).parent / "data"
ROOT = Path(__file__).parent.parent

TIERS = ("unit", "solve")


def write_variant(src: Path, dst_dir: Path, scheme: str | None = None, knots: int | None = None,
                  **top) -> Path:
    """Copy a problem file with another scheme / knot count / top-level fields."""
    data = yaml.safe_load(src.read_text())
    if scheme:
        data["transcription"] = {**data.get("transcription", {}), "scheme": scheme}
    if knots:
        for ph in data["sequence"]:
            ph["knots"] = knots
    data.update(top)
    out = dst_dir / f"{src.stem}_{scheme or 'default'}_{knots or 'k'}.yaml"
    out.write_text(yaml.safe_dump(data, sort_keys=False))
    return out


def converged(sol):
    """Return ``sol`` if Ipopt converged; otherwise fail the test with the solver's status."""
    s = sol.summary
    if not sol.success:
        pytest.fail(f"the solve did not converge: status {s.get('status')!r} after "
                    f"{s.get('iterations')} iterations", pytrace=False)
    return sol


@pytest.fixture
def solve_variant(tmp_path):
    def run(name: str, scheme: str | None = None, knots: int | None = None, **top):
        path = write_variant(DATA / f"{name}.yaml", tmp_path, scheme, knots, **top)
        return hybridopt.load(path).solve()
    return run


# -- tiers: every test is `unit` or `solve`, and a `unit` test never runs Ipopt ------------------


def tier_of(item: pytest.Item) -> list[str]:
    """The tier markers on ``item`` (from the function, its class and its module)."""
    return sorted({m.name for m in item.iter_markers() if m.name in TIERS})


@pytest.hookimpl(tryfirst=True)
def pytest_collection_modifyitems(config, items):
    bad = []
    for item in items:
        tiers = tier_of(item)
        if len(tiers) != 1:
            bad.append(f"{item.nodeid}: {'no tier marker' if not tiers else 'both unit and solve'}")
        elif tiers == ["unit"] and item.get_closest_marker("slow"):
            bad.append(f"{item.nodeid}: marked unit and slow (slow goes with solve)")
    if bad:
        raise pytest.UsageError(
            "every test needs exactly one of the markers unit (no Ipopt solve) or solve "
            "(module-level `pytestmark = pytest.mark.unit` or a decorator):\n  " + "\n  ".join(bad))


class _IpoptWatch:
    """Watch ``casadi.nlpsol``: cap max_iter (HYBRIDOPT_TEST_MAX_ITER), record solves per test."""

    def __init__(self, real):
        self.real = real
        self.item: pytest.Item | None = None
        self.calls: list[str] = []

    def __call__(self, *args):
        args = list(args)
        plugin = args[1] if len(args) > 1 and isinstance(args[1], str) else ""
        if plugin == "ipopt":
            opts = dict(args[3]) if len(args) > 3 and isinstance(args[3], dict) else {}
            nested = isinstance(opts.get("ipopt"), dict)
            ipopt = dict(opts["ipopt"]) if nested else {}
            key = "max_iter" if nested else "ipopt.max_iter"
            current = (ipopt if nested else opts).get(key)
            cap = os.environ.get("HYBRIDOPT_TEST_MAX_ITER")
            if cap:
                capped = int(cap) if current is None else min(int(current), int(cap))
                if nested:
                    ipopt[key] = capped
                    opts["ipopt"] = ipopt
                else:
                    opts[key] = capped
                current = capped
            if len(args) > 3:
                args[3] = opts
            else:
                args.append(opts)
            # max_iter 0 is no solve (the problem file's option probe); anything else is
            if current != 0 and self.item is not None:
                call = f"casadi.nlpsol({args[0]!r}, 'ipopt')"
                self.calls.append(call)
                if tier_of(self.item) == ["unit"]:
                    pytest.fail(_unit_message(self.item, [call]), pytrace=False)
        return self.real(*args)


def _unit_message(item: pytest.Item, calls: list[str]) -> str:
    return (f"{item.nodeid} is marked unit but runs Ipopt ({', '.join(dict.fromkeys(calls))}); "
            "mark it solve, or test the piece without the solve")


_WATCH = pytest.StashKey[_IpoptWatch]()
_PATCH = pytest.StashKey[pytest.MonkeyPatch]()


def pytest_configure(config):
    # for the whole session, not per test: a module-scoped fixture solves outside any test's
    # function-scoped monkeypatch, and its solve must still be seen (and capped)
    patch = config.stash[_PATCH] = pytest.MonkeyPatch()
    watch = config.stash[_WATCH] = _IpoptWatch(ca.nlpsol)
    patch.setattr(ca, "nlpsol", watch)


def pytest_unconfigure(config):
    if _PATCH in config.stash:
        config.stash[_PATCH].undo()


def _watched(item: pytest.Item):
    """Run one phase of ``item`` with its Ipopt calls recorded; fail a unit test that solved."""
    watch = item.config.stash.get(_WATCH, None)
    if watch is None:
        return (yield)
    watch.item, watch.calls = item, []
    try:
        result = yield
    finally:
        watch.item = None
    if watch.calls and tier_of(item) == ["unit"]:  # also when the code under test swallowed the failure
        pytest.fail(_unit_message(item, watch.calls), pytrace=False)
    return result


@pytest.hookimpl(wrapper=True)
def pytest_runtest_setup(item):
    return (yield from _watched(item))


@pytest.hookimpl(wrapper=True)
def pytest_runtest_call(item):
    return (yield from _watched(item))


# -- skips: listed in every run (-rs in pyproject's addopts), a failure when CI=true ----------------

def _in_ci() -> bool:
    return os.environ.get("CI", "").lower() == "true"


_SKIPPED: list[str] = []  # node ids of this session's skipped tests (and skipped modules)


def pytest_sessionstart(session):
    _SKIPPED.clear()


def _note_skip(report) -> None:
    if report.skipped and not hasattr(report, "wasxfail"):
        _SKIPPED.append(report.nodeid)


def pytest_runtest_logreport(report):
    _note_skip(report)


def pytest_collectreport(report):
    _note_skip(report)


def pytest_sessionfinish(session, exitstatus):
    if _in_ci() and _SKIPPED and session.exitstatus == pytest.ExitCode.OK:
        session.exitstatus = pytest.ExitCode.TESTS_FAILED


def pytest_terminal_summary(terminalreporter, exitstatus, config):
    if _in_ci() and _SKIPPED:
        terminalreporter.write_line(
            f"CI=true: {len(_SKIPPED)} skipped test(s) fail the run (CI installs every optional "
            f"dependency, so nothing may be skipped): {', '.join(dict.fromkeys(_SKIPPED))}", red=True)
