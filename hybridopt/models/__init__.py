"""Models: hybrid (modes, guards, jumps), contact (mass, forces, contacts), mechanical, drawings.

A model knows physics and nothing of knots; the transcriptions read it.
"""

from hybridopt.models.contact import Contact, ContactModel
from hybridopt.models.drawing import Drawing, DrawingBody
from hybridopt.models.hybrid import HybridModel, Mode, Transition
from hybridopt.models.mechanical import MechanicalModel
from hybridopt.models.symbols import ModelError, PathConstraint

__all__ = ["Contact", "ContactModel", "Drawing", "DrawingBody", "HybridModel", "MechanicalModel", "Mode",
           "ModelError",
           "PathConstraint", "Transition"]
