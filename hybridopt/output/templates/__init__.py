"""Starting points for new problem files: commented YAML templates that ``solve`` solves as they are.

Each template is a ``<name>.yaml`` file beside this module (package data); its first comment
line says what it solves. ``hybridopt new TEMPLATE FILE`` copies one, never over an existing file.
"""

from __future__ import annotations

import os
import tempfile
from importlib import resources
from pathlib import Path


class TemplateError(ValueError):
    """An unknown template name, or a target file that exists already."""


def names() -> list[str]:
    """Return the template names, sorted (``point-mass``, ``bouncing``, ...)."""
    folder = resources.files(__name__)
    return sorted(p.name[:-5] for p in folder.iterdir() if p.name.endswith(".yaml"))


def text(name: str) -> str:
    """Return the YAML text of template ``name``."""
    if name not in names():
        raise TemplateError(f"TEMPLATE: unknown template {name!r}; templates are: {', '.join(names())}")
    return resources.files(__name__).joinpath(f"{name}.yaml").read_text(encoding="utf-8")


def summary(name: str) -> str:
    """Return what template ``name`` solves: the first sentence of its opening comment."""
    words = []
    for line in text(name).splitlines():
        if not line.startswith("#") or not line.strip("# "):
            break
        words.append(line.lstrip("# ").rstrip())
    sentence = " ".join(words)
    return sentence.split(". ")[0].rstrip(".")


def listing() -> str:
    """Return the text of ``hybridopt new --list``: one line per template."""
    rows = names()
    width = max(len(n) for n in rows)
    return "\n".join(f"{n:<{width}}  {summary(n)}" for n in rows)


def write(name: str, path: str | Path) -> Path:
    """Write template ``name`` to ``path``; refuse (TemplateError) if ``path`` exists.

    The text goes to a temporary file that is then hard-linked to ``path``: a reader never sees
    half a file, and a file that appears meanwhile is not overwritten (the link fails).
    """
    body = text(name)
    path = Path(path)
    if path.exists():
        raise TemplateError(f"FILE: {path} exists already; hybridopt new never overwrites a file "
                            "(choose another name or remove it)")
    if path.suffix not in (".yaml", ".yml"):
        raise TemplateError(f"FILE: expected a .yaml or .yml file name, found {str(path)!r}")
    if not path.parent.is_dir():
        raise TemplateError(f"FILE: the directory {path.parent} does not exist")
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(body)
        os.chmod(tmp, 0o644)
        os.link(tmp, path)
    except FileExistsError:
        raise TemplateError(f"FILE: {path} exists already; hybridopt new never overwrites a file") from None
    finally:
        os.unlink(tmp)
    return path
