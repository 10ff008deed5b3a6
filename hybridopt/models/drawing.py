"""How a planar model is drawn: point bodies, links between them, the ground line."""

from __future__ import annotations

from dataclasses import dataclass, field


@dataclass
class DrawingBody:
    """A point body drawn as a disc at ``(x, z)`` given by state names."""

    name: str
    x: str
    z: str
    radius: float = 0.05
    color: str = "C0"


@dataclass
class Drawing:
    """How to draw a planar model: bodies (discs), links between them, and the ground height."""

    bodies: list[DrawingBody] = field(default_factory=list)
    links: list[tuple[str, str]] = field(default_factory=list)
    ground: float | None = 0.0
