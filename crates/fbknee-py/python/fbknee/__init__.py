"""fbknee: four-bar knee kinematics for bipedal robots (Python bindings of fbknee-core).

Conventions (SPEC.md): SI units, angles in rad, absolute body angles from the upward
vertical, counter-clockwise positive; four-bar quantities are in the shin frame, relative to
the shin's top point K_s. Arrays come back as new 1-D C-contiguous float64 numpy arrays.

- ``Model``: the robot model as data (TOML, JSON, dict, file), always validated.
- ``FourBar``: the four-bar knee, one pose (``pose``) or vectorised (``curve``);
  ``fourbar_report``: its analysis tables, as ``fbknee fourbar --format json`` prints them.
- ``Biped``: the closed-loop biped (SPEC §4–§8): mass matrix, Jacobians, points, energies,
  state completion, inverse and forward dynamics, impacts. Contacts are named ``"flat1"``,
  ``"heel2"``, ``"toe1"``, ...
- ``Gait``: a cyclic gait (SPEC §9; gait 1 or 2) on a model at a speed: its built-in start,
  and ``evaluate(params)`` into the criterion ``C_W``, the constraints ``g <= 0`` and the
  record (time series as numpy arrays, impacts).
- ``optimize``: the SQP of SPEC §10 on a gait, by default in the core's basin-aware
  search (``search=False``: one start and its perturbations), returning an
  ``OptimizeResult`` (with the search's ``certificate`` and ``basins``); ``pool=`` takes
  result files, folders and earlier ``OptimizeResult``s as warm starts.
- ``read_params``: a parameter or result file read for a ``Gait`` as the CLI's
  ``--params`` reads it: ``(params, chart)``.
- ``GaitNlp``: the same NLP as the SQP sees it (scaled chart variables, bounds, objective,
  constraints, finite-difference derivatives), for other solvers such as scipy's SLSQP.
- ``sweep``: gait optimisations over every (gait, knee, speed) (Figs. 13 and 18), locally
  (``run_sweep_cases``, the core's threaded sweep) or per series on a ``dask.distributed``
  cluster (pure Python, ``fbknee.sweep``).
- ``codesign``: the four-bar's lengths optimised together with the gait of every speed
  (``fbknee codesign``); ``read_codesign`` reads its ``codesign.json`` back.
- ``simulate``: the hybrid simulation of a result file's gait under the core's controller
  (``fbknee simulate``): steps walked, falls, tracking, ``C_W``, Floquet multipliers, push.
- ``paper_claims``: the claims of SPEC §11 judged on the ``results.json`` of
  ``fbknee reproduce`` (the same rules as its REPORT.md).
- ``parse_speed``, ``parse_speeds``: speeds as text (``"2.2km/h"``, ``"1.0:4.0:0.2km/h"``),
  read by the core's one parser, the CLI's, into km/h.
- Errors: every exception is a ``FbkneeError``, itself a ``ValueError``; one subclass per
  kind of bad input (``InvalidParameterError``, ``ParseError``, ...), carrying the offending
  field and value as attributes.
"""

from fbknee._fbknee import (
    BadFileError,
    Biped,
    CannotAssembleError,
    DimensionError,
    FbkneeError,
    FourBar,
    Gait,
    GaitNlp,
    InvalidParameterError,
    IoError,
    Model,
    NotConvergedError,
    NotFiniteError,
    OptimizeResult,
    OutOfReachError,
    ParseError,
    SingularError,
    UnknownOptionError,
    __version__,
    codesign,
    export_mjcf,
    export_urdf,
    fourbar_report,
    optimize,
    paper_claims,
    parse_speed,
    parse_speeds,
    read_codesign,
    read_params,
    run_sweep_cases,
    simulate,
)
from fbknee.sweep import sweep, to_array as sweep_to_array

__all__ = [
    "codesign",
    "read_codesign",
    "export_mjcf",
    "export_urdf",
    "Model",
    "FourBar",
    "Biped",
    "Gait",
    "optimize",
    "OptimizeResult",
    "read_params",
    "GaitNlp",
    "run_sweep_cases",
    "sweep",
    "simulate",
    "sweep_to_array",
    "fourbar_report",
    "paper_claims",
    "parse_speed",
    "parse_speeds",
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
    "BadFileError",
    "__version__",
]
