"""fbknee: four-bar knee kinematics for bipedal robots (Python bindings of fbknee-core).

Conventions (SPEC.md): SI units, angles in rad, absolute body angles from the upward
vertical, counter-clockwise positive; four-bar quantities are in the shin frame, relative to
the shin's top point K_s. Arrays come back as new 1-D C-contiguous float64 numpy arrays.

- ``Model``: the robot model as data (TOML, JSON, dict, file), always validated.
- ``FourBar``: the four-bar knee, one pose (``pose``) or vectorised (``curve``).
- ``Biped``: the closed-loop biped (SPEC §4–§8): mass matrix, Jacobians, points, energies,
  state completion, inverse and forward dynamics, impacts. Contacts are named ``"flat1"``,
  ``"heel2"``, ``"toe1"``, ...
- Errors: every exception is a ``FbkneeError``, itself a ``ValueError``; one subclass per
  kind of bad input (``InvalidParameterError``, ``ParseError``, ...), carrying the offending
  field and value as attributes.
"""

from fbknee._fbknee import (
    Biped,
    CannotAssembleError,
    DimensionError,
    FbkneeError,
    FourBar,
    InvalidParameterError,
    IoError,
    Model,
    NotConvergedError,
    NotFiniteError,
    OutOfReachError,
    ParseError,
    SingularError,
    UnknownOptionError,
    __version__,
)

__all__ = [
    "Model",
    "FourBar",
    "Biped",
    "FbkneeError",
    "InvalidParameterError",
    "ParseError",
    "IoError",
    "CannotAssembleError",
    "OutOfReachError",
    "DimensionError",
    "NotFiniteError",
    "NotConvergedError",
    "SingularError",
    "UnknownOptionError",
    "__version__",
]
