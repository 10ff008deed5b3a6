"""Shared helpers: solve a problem file, optionally with another scheme or knot count."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

import hybridopt

DATA = Path(__file__).parent / "data"
ROOT = Path(__file__).parent.parent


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


@pytest.fixture
def solve_variant(tmp_path):
    def run(name: str, scheme: str | None = None, knots: int | None = None, **top):
        path = write_variant(DATA / f"{name}.yaml", tmp_path, scheme, knots, **top)
        return hybridopt.load(path).solve()
    return run


def run_cli(capsys, *argv) -> tuple[int, str, str]:
    """Run ``hybridopt ARGV`` in-process; return (exit code, stdout, stderr)."""
    from hybridopt.cli import main

    capsys.readouterr()
    rc = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return rc, out, err


def no_internal_failure(err: str) -> bool:
    """Whether stderr is free of the marks of an unplanned error."""
    return not any(m in err for m in ("internal failure", "Traceback", "NoneType", ".cpp",
                                      "set_int_max_str_digits", "<unicode string>"))
