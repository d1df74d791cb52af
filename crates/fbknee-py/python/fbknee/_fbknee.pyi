# Type stubs of the native module fbknee._fbknee; tests/python/test_stubs.py checks them
# against the module both ways (names, methods, properties, static methods, signatures).
# Names starting with `_` are typing helpers that exist only here.
import os
from typing import Any, Literal, NotRequired, Optional, Sequence, TypedDict, Union, final

import numpy as np
from numpy.typing import NDArray

__version__: str

_KneeKind = Literal["crossed", "open", "revolute"]
_FourBarKind = Literal["crossed", "open"]
_MotorPlace = Literal["shin_b", "shin_a", "thigh_c", "thigh_d", "flexion"]
_SingularityKind = Literal["motor_dead_point", "assembly_limit"]
_Contact = Literal["flat1", "flat2", "heel1", "heel2", "toe1", "toe2"]
_RearBranch = Literal["flexed", "extended", "smallest_non_negative"]
_GrashofClass = Literal[
    "double_crank",
    "crank_rocker",
    "rocker_crank",
    "double_rocker",
    "change_point",
    "triple_rocker",
]

class _Pose(TypedDict):
    theta: float
    phi_b: float
    phi_d: float
    dphi: NDArray[np.float64]
    ddphi: NDArray[np.float64]
    A: NDArray[np.float64]
    B: NDArray[np.float64]
    C: NDArray[np.float64]
    D: NDArray[np.float64]
    K_t: NDArray[np.float64]
    dk_t: NDArray[np.float64]
    ddk_t: NDArray[np.float64]
    beta: float
    mu: float
    icr: Optional[NDArray[np.float64]]

class _Curve(TypedDict):
    theta: NDArray[np.float64]
    alpha: NDArray[np.float64]
    dalpha_dtheta: NDArray[np.float64]
    dtheta_dalpha: NDArray[np.float64]
    d2theta_dalpha2: NDArray[np.float64]
    mu: NDArray[np.float64]
    beta: NDArray[np.float64]
    phi_b: NDArray[np.float64]
    phi_d: NDArray[np.float64]
    icr_x: NDArray[np.float64]
    icr_y: NDArray[np.float64]
    k_t_x: NDArray[np.float64]
    k_t_y: NDArray[np.float64]

class _SingleSupportForces(TypedDict):
    torques: NDArray[np.float64]
    loop_forces: NDArray[np.float64]
    reaction: NDArray[np.float64]
    zmp_x: float

class _DoubleSupportForces(TypedDict):
    torques: NDArray[np.float64]
    loop_forces: NDArray[np.float64]
    front_heel: NDArray[np.float64]
    rear_toe: NDArray[np.float64]

class _ForwardDynamics(TypedDict):
    xdd: NDArray[np.float64]
    multipliers: NDArray[np.float64]

class _ContactImpulse(TypedDict):
    kind: Literal["flat", "heel", "toe"]
    leg: Literal[1, 2]
    impulse: NDArray[np.float64]
    cop_x: Optional[float]

class _ImpactValidity(TypedDict):
    normal_impulse_positive: bool
    friction_cone: bool
    cop_inside_foot: bool
    leaving_upwards: bool

class _Impact(TypedDict):
    xd_plus: NDArray[np.float64]
    loop_impulses: NDArray[np.float64]
    contacts: list[_ContactImpulse]
    kinetic: tuple[float, float]
    foot_vy_plus: NDArray[np.float64]
    validity: _ImpactValidity

_GaitNumber = Literal[1, 2]
_Phase = Literal["ds", "ss"]
_ConstraintPhase = Literal["ds", "ss", "toe_impact", "heel_impact", "impact", "gait"]
_Status = Literal[
    "converged",
    "infeasible",
    "max_iterations",
    "step_too_small",
    "qp_failure",
    "evaluation_failed",
    "interrupted",
]

class _GaitImpact(TypedDict):
    name: Literal["flat", "toe", "heel"]
    t: float
    x: NDArray[np.float64]
    xd_minus: NDArray[np.float64]
    xd_plus: NDArray[np.float64]
    contacts: list[_ContactImpulse]
    kinetic: tuple[float, float]
    validity: _ImpactValidity

class _HeelStrikeCone(TypedDict):
    heel_velocity: NDArray[np.float64]
    normal_directions_deg: NDArray[np.float64]
    largest_gap_deg: float
    only_at_rest: bool

class _BoundaryJump(TypedDict):
    name: str
    t: float
    position: float
    velocity: float

class _PhaseEnergy(TypedDict):
    phase: _Phase
    work: float
    energy_change: float

class _StepPhysics(TypedDict):
    boundaries: list[_BoundaryJump]
    max_position_jump: float
    max_velocity_jump: float
    energy_start: float
    energy_end: float
    work: float
    positive_work: float
    impact_losses: float
    energy_residual: float
    closure_gap: float
    energy_residual_relative: float
    phases: list[_PhaseEnergy]
    grid_factor: int
    criterion_fine: Optional[float]
    physical: bool
    failures: list[str]

class _Refinement(TypedDict):
    rounds: int
    points_added: list[int]
    rows_added: int
    iterations: int
    criterion_before: float
    max_violation_fine_before: float
    criterion_after: float
    max_violation_fine_after: float
    holds: bool
    points_ss: list[float]
    points_ds: list[float]

class _GaitEvaluation(TypedDict):
    gait: _GaitNumber
    knee: _KneeKind
    speed_kmh: float
    criterion: float
    constraints: NDArray[np.float64]
    max_violation: float
    feasible: bool
    t: NDArray[np.float64]
    phase: list[_Phase]
    x: NDArray[np.float64]
    xd: NDArray[np.float64]
    xdd: NDArray[np.float64]
    torques: NDArray[np.float64]
    joint_speeds: NDArray[np.float64]
    reaction: list[NDArray[np.float64]]
    ground_force: NDArray[np.float64]
    zmp_x: NDArray[np.float64]
    com: NDArray[np.float64]
    hip: NDArray[np.float64]
    kinetic: NDArray[np.float64]
    potential: NDArray[np.float64]
    step_length: float
    duration: float
    duration_ds: float
    duration_ss: float
    criterion_ds: float
    criterion_ss: float
    impacts: list[_GaitImpact]
    heel_strike_cone: NotRequired[_HeelStrikeCone]  # gait 2 only
    params: NDArray[np.float64]
    param_names: list[str]
    physical: bool
    physics: Optional[_StepPhysics]

class _StartSummary(TypedDict):
    start: int
    status: _Status
    criterion: float
    max_violation: float
    iterations: int

class _IterationRecord(TypedDict):
    iteration: int
    objective: float
    max_violation: float
    step_norm: float
    kkt: float
    merit: float
    penalty: float
    alpha: float
    hessian_reset: bool
    elapsed_s: float

class FbkneeError(ValueError): ...

class InvalidParameterError(FbkneeError):
    field: str
    value: float
    reason: str

class ParseError(FbkneeError):
    format: str
    message: str

class IoError(FbkneeError, OSError):
    #: Also OSError's ``errno``, ``strerror`` and ``filename`` (None unless the operating
    #: system reported the failure).
    path: str
    message: str

class CannotAssembleError(FbkneeError):
    what: str
    theta: float
    theta_deg: float

class OutOfReachError(FbkneeError):
    what: str
    value: float
    lo: float
    hi: float

class DimensionError(FbkneeError):
    what: str
    #: Expected and given length (or number of dimensions); None when the input is not
    #: an array of float64 at all.
    expected: Optional[int]
    got: Optional[int]

class NotFiniteError(FbkneeError):
    what: str

class NotConvergedError(FbkneeError):
    what: str
    iterations: int
    residual: float

class SingularError(FbkneeError):
    what: str

class UnknownOptionError(FbkneeError):
    what: str
    value: str
    expected: str

class BadFileError(FbkneeError):
    """A file's content is not what it must be (a result file without its record, a
    sweep folder's journal line that is not a row, a sweep folder that cannot be started
    or resumed as asked)."""

    path: str
    message: str

def codesign(
    gait: int = 1,
    knee: Optional[Literal["crossed", "open"]] = None,
    motor: Optional[str] = None,
    speeds: Optional[Union[str, float, Sequence[float]]] = None,
    weights: Optional[Sequence[float]] = None,
    model: Optional[Model] = None,
    out: Optional[Union[str, os.PathLike[str]]] = None,
    samples: Optional[int] = None,
    quick: bool = False,
    design_points: Optional[int] = None,
    references: bool = True,
    jobs: Optional[int] = None,
) -> dict[str, Any]:
    """Co-designs the four-bar knee with its gait, as ``fbknee codesign``: minimises
    ``C_W`` at one speed, or the weighted mean over ``speeds`` (one gait per speed, one
    linkage for all), over the lengths ``a, b, c, d`` and every speed's gait parameters
    together. ``motor`` a place or ``"all"``; ``speeds`` km/h as numbers or the CLI's
    text; ``model``'s ``[codesign]`` table gives the bounds and the mass per metre;
    ``out`` a folder for ``winner.toml`` and ``codesign.json``. Returns the report as a
    dict (``codesign.json``'s content, plus ``written`` with ``out``). Raises the model's
    errors, InvalidParameterError (bounds admitting no linkage, before any
    optimisation), UnknownOptionError. The GIL is released; Ctrl-C raises
    KeyboardInterrupt within one SQP iteration."""

def read_codesign(path: Union[str, os.PathLike[str]]) -> dict[str, Any]:
    """Reads a ``codesign.json`` (or the folder holding it) back as the dict
    ``codesign`` returns. Raises BadFileError when it is not one."""

def export_mjcf(
    path: Union[str, os.PathLike[str]],
    model: Optional[Model] = None,
    result: Optional[Union[str, os.PathLike[str]]] = None,
) -> list[str]:
    """Writes the biped as MuJoCo MJCF to ``path`` (atomically), as ``fbknee export
    --format mjcf``: ``model`` (default: the built-in one) or, with ``result`` (a result
    file of ``fbknee optimize`` or ``evaluate --out``), the result's model, its initial
    state as the keyframe ``initial`` and its trajectory as ``<stem>.trajectory.csv``
    beside the XML. Returns the paths written, the XML first. Raises the model's errors,
    BadFileError (a result that does not fit), IoError."""

def export_urdf(
    path: Union[str, os.PathLike[str]],
    model: Optional[Model] = None,
    result: Optional[Union[str, os.PathLike[str]]] = None,
) -> list[str]:
    """Writes the biped's spanning tree as URDF to ``path`` and its loop closures to
    ``<stem>.loops.json`` beside it (URDF cannot hold closed loops), as ``fbknee export
    --format urdf``. ``model`` as for ``export_mjcf``, or the model of the result file
    ``result``. Returns the paths written, the URDF first."""

def simulate(
    result: Union[str, os.PathLike[str]],
    steps: int = 20,
    kp: float = 200.0,
    kd: float = 20.0,
    computed_torque: bool = False,
    motor_limits: bool = True,
    integrator: Literal["rk4", "adaptive"] = "rk4",
    dt: Optional[float] = None,
    tol: Optional[float] = None,
    stability: bool = False,
    push: bool = False,
) -> dict[str, Any]:
    """Simulates the gait of a result file as ``fbknee simulate`` does (docs/SIMULATE.md):
    ``steps`` steps under feed-forward + PD (``kp`` N m/rad, ``kd`` N m s/rad) or
    ``computed_torque`` (``kp`` 1/s², ``kd`` 1/s), motor saturation unless
    ``motor_limits=False``; ``stability`` adds the Floquet multipliers, ``push`` the push
    test. Returns the dict of the CLI's ``--out`` JSON; ``trajectory`` holds numpy arrays.
    Raises InvalidParameterError (bad gains, steps, integrator settings),
    UnknownOptionError (integrator), BadFileError, IoError. Releases the GIL."""

def fourbar_report(
    model: Optional[Model] = None,
    knee: Optional[Literal["crossed", "open"]] = None,
    motor: Optional[str] = None,
    range: Literal["usable", "full"] = "usable",
    step_deg: float = 1.0,
) -> dict[str, Any]:
    """The four-bar knee's analysis tables, as ``fbknee fourbar --format json`` prints
    them: ``summary`` (lengths, Grashof class, singular angles with the motor angle there,
    usable range, where ``mu >= mu_min``, joint range) and ``curve`` (one dict per
    flexion: theta, alpha, d alpha / d theta, mu, beta, ICR, K_t; None where a value does
    not exist). ``range``: ``"usable"`` or ``"full"``; ``step_deg`` in [0.001, 90].
    Raises UnknownOptionError, InvalidParameterError (a revolute knee, a bad step)."""

def paper_claims(path: Union[str, os.PathLike[str]]) -> dict[str, Any]:
    """The claims of SPEC §11 judged on a reproduction: ``path`` is the ``results.json``
    that ``fbknee reproduce --out DIR`` writes (or ``DIR``). A dict with
    ``reference_kmh``, ``series_speeds``, ``claims`` (id, text, holds, verdict, numbers,
    figures, line), ``knee_verdicts`` (the four-bar against the plain and mass-matched
    revolute knee per knee variant, gait and speed, on the best optimum found),
    ``comparison`` (the knee variants at 2.2 km/h) and ``comparison_sentence``; the same
    numbers as the run's REPORT.md. Raises BadFileError (not such a file), IoError."""

def parse_speed(text: str) -> float:
    """One walking speed with its unit (``"2.2km/h"``, ``"0.61 m/s"``), read as the
    CLI's ``--speed`` reads it, in km/h. Raises InvalidParameterError (field ``speed``)
    for a bare number, another unit, or a speed that is not positive and finite."""

def parse_speeds(text: str) -> list[float]:
    """The speeds of a sweep, read as the CLI's ``--speeds`` reads them, in km/h: a
    range ``"START:STOP:STEP UNIT"`` (``"1.0:4.0:0.2km/h"``, the stop included when on
    the grid) or a list ``"2.0,2.2,2.4km/h"``. Raises InvalidParameterError (field
    ``speeds``) when refused."""

@final
class Model:
    @staticmethod
    def default(knee: _KneeKind = "crossed") -> Model: ...
    @staticmethod
    def from_file(path: Union[str, os.PathLike[str]]) -> Model: ...
    @staticmethod
    def from_toml(text: str) -> Model: ...
    @staticmethod
    def from_json(text: str) -> Model: ...
    @staticmethod
    def from_dict(d: dict[str, Any]) -> Model: ...
    def to_file(self, path: Union[str, os.PathLike[str]]) -> None: ...
    def to_toml(self) -> str: ...
    def to_json(self) -> str: ...
    def to_dict(self) -> dict[str, Any]: ...
    @property
    def knee_kind(self) -> _KneeKind: ...
    @property
    def motor(self) -> _MotorPlace: ...
    @property
    def total_mass(self) -> float: ...
    def __eq__(self, other: object, /) -> bool: ...
    def __repr__(self) -> str: ...

@final
class FourBar:
    def __new__(cls, knee: _FourBarKind = "crossed", motor: _MotorPlace = "shin_b") -> FourBar: ...
    @staticmethod
    def from_model(model: Model) -> FourBar: ...
    @property
    def a(self) -> float: ...
    @property
    def b(self) -> float: ...
    @property
    def c(self) -> float: ...
    @property
    def d(self) -> float: ...
    @property
    def kind(self) -> _FourBarKind: ...
    @property
    def motor(self) -> _MotorPlace: ...
    @property
    def branch(self) -> float: ...
    def pose(self, theta: float) -> _Pose: ...
    def curve(self, theta: NDArray[np.float64]) -> _Curve: ...
    def motor_state(self, theta: float) -> tuple[float, float, float]: ...
    def theta_from_motor(self, alpha: float) -> float: ...
    def bar_angles(self, q_shin: float, q_thigh: float) -> tuple[float, float]: ...
    def singularities(self) -> list[tuple[float, _SingularityKind]]: ...
    def usable_range(self) -> tuple[float, float]: ...
    def grashof(self) -> _GrashofClass: ...
    def freudenstein(self, phi_b: float, theta: float) -> float: ...
    def __eq__(self, other: object, /) -> bool: ...
    def __repr__(self) -> str: ...

@final
class Biped:
    @staticmethod
    def default(knee: _KneeKind = "crossed") -> Biped: ...
    @staticmethod
    def from_file(path: Union[str, os.PathLike[str]]) -> Biped: ...
    @staticmethod
    def from_model(model: Model) -> Biped: ...
    @property
    def model(self) -> Model: ...
    @property
    def n(self) -> int: ...
    @property
    def n_loop(self) -> int: ...
    @property
    def coordinates(self) -> list[str]: ...
    @property
    def torque_names(self) -> list[str]: ...
    @property
    def total_mass(self) -> float: ...
    @property
    def knee_kind(self) -> _KneeKind: ...
    def mass_matrix(self, x: NDArray[np.float64]) -> NDArray[np.float64]: ...
    def bias_forces(self, x: NDArray[np.float64], xd: NDArray[np.float64]) -> NDArray[np.float64]: ...
    def gravity_forces(self, x: NDArray[np.float64]) -> NDArray[np.float64]: ...
    def actuation_matrix(self) -> NDArray[np.float64]: ...
    def loop_jacobian(self, x: NDArray[np.float64]) -> NDArray[np.float64]: ...
    def loop_jdot_xd(self, x: NDArray[np.float64], xd: NDArray[np.float64]) -> NDArray[np.float64]: ...
    def loop_residual(self, x: NDArray[np.float64]) -> NDArray[np.float64]: ...
    def contact_jacobian(
        self, x: NDArray[np.float64], xd: NDArray[np.float64], contact: _Contact
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]: ...
    def contact_position(self, x: NDArray[np.float64], contact: _Contact) -> NDArray[np.float64]: ...
    def points(self, x: NDArray[np.float64]) -> dict[str, NDArray[np.float64]]: ...
    def com(self, x: NDArray[np.float64]) -> NDArray[np.float64]: ...
    def com_velocity(self, x: NDArray[np.float64], xd: NDArray[np.float64]) -> NDArray[np.float64]: ...
    def kinetic_energy(self, x: NDArray[np.float64], xd: NDArray[np.float64]) -> float: ...
    def potential_energy(self, x: NDArray[np.float64]) -> float: ...
    def linear_momentum(self, x: NDArray[np.float64], xd: NDArray[np.float64]) -> NDArray[np.float64]: ...
    def angular_momentum(
        self, x: NDArray[np.float64], xd: NDArray[np.float64], point: NDArray[np.float64]
    ) -> float: ...
    def complete_single_support(
        self, q: NDArray[np.float64], qd: NDArray[np.float64], qdd: NDArray[np.float64]
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]: ...
    def complete_double_support(
        self,
        q: NDArray[np.float64],
        qd: NDArray[np.float64],
        qdd: NDArray[np.float64],
        step: float,
        rear_branch: _RearBranch = "flexed",
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]: ...
    def inverse_dynamics_single_support(
        self,
        x: NDArray[np.float64],
        xd: NDArray[np.float64],
        xdd: NDArray[np.float64],
        reduced: bool = False,
    ) -> _SingleSupportForces: ...
    def inverse_dynamics_double_support(
        self,
        x: NDArray[np.float64],
        xd: NDArray[np.float64],
        xdd: NDArray[np.float64],
        rear_toe_fx: float,
    ) -> _DoubleSupportForces: ...
    def forward_dynamics(
        self,
        x: NDArray[np.float64],
        xd: NDArray[np.float64],
        torques: NDArray[np.float64],
        contacts: Sequence[_Contact] = ["flat1"],
    ) -> _ForwardDynamics: ...
    def impact(
        self,
        x: NDArray[np.float64],
        xd_minus: NDArray[np.float64],
        after: Sequence[_Contact] = ["flat2"],
        leaving: Sequence[_Contact] = ["flat1"],
    ) -> _Impact: ...
    def __repr__(self) -> str: ...

@final
class Gait:
    def __new__(
        cls,
        gait: _GaitNumber,
        model: Optional[Model] = None,
        knee: Optional[_KneeKind] = None,
        speed_kmh: Optional[float] = None,
        samples: Optional[int] = None,
    ) -> Gait: ...
    @property
    def gait(self) -> _GaitNumber: ...
    @property
    def knee(self) -> _KneeKind: ...
    @property
    def speed_kmh(self) -> float: ...
    @property
    def samples(self) -> int: ...
    @property
    def samples_ds(self) -> int: ...
    @property
    def model(self) -> Model: ...
    @property
    def n_params(self) -> int: ...
    @property
    def parameter_names(self) -> list[str]: ...
    @property
    def n_constraints(self) -> int: ...
    def initial_guess(self) -> NDArray[np.float64]: ...
    def paper_params(self) -> NDArray[np.float64]: ...
    def evaluate(self, params: NDArray[np.float64]) -> _GaitEvaluation: ...
    def evaluate_chart(self, chart: NDArray[np.float64]) -> _GaitEvaluation: ...
    def constraint_names(
        self, params: NDArray[np.float64]
    ) -> list[tuple[str, _ConstraintPhase, float]]: ...
    def record_json(self, params: NDArray[np.float64]) -> str: ...
    def __repr__(self) -> str: ...

@final
class _Certificate(TypedDict):
    starts_run: int
    starts_finished: int
    starts_cut: int
    starts_failed: int
    starts_unphysical: int
    starts_skipped: int
    design_screened: int
    distinct_optima: int
    best_reached: int
    best_reached_once: bool
    best_start: int
    interrupted: bool
    evaluations: int
    elapsed_s: float
    theta_star: float
    flexion_names: list[str]

class _Basin(TypedDict):
    criterion: float
    feasible: bool
    physical: bool
    max_violation: float
    status: _Status
    branches: list[Literal["extended", "flexed"]]
    t_ds: Optional[float]
    step_length: float
    reached: int
    members: list[int]
    best_start: int
    chart: NDArray[np.float64]
    params: NDArray[np.float64]
    refined_criterion: Optional[float]

class _SearchStart(TypedDict):
    index: int
    origin: str
    pool_source: Optional[str]
    outcome: Literal["finished", "cut", "failed", "unphysical"]
    criterion: float
    max_violation: float
    feasible: bool
    iterations: int
    basin: Optional[int]
    error: Optional[str]

class OptimizeResult:
    @property
    def status(self) -> _Status: ...
    @property
    def success(self) -> bool: ...
    @property
    def feasible(self) -> bool: ...
    @property
    def physical(self) -> bool: ...
    @property
    def physics(self) -> Optional[_StepPhysics]: ...
    @property
    def refinement(self) -> Optional[_Refinement]: ...
    @property
    def criterion(self) -> float: ...
    @property
    def params(self) -> NDArray[np.float64]: ...
    @property
    def params_reproduce(self) -> bool: ...
    @property
    def chart(self) -> NDArray[np.float64]: ...
    @property
    def chart_names(self) -> list[str]: ...
    @property
    def iterations(self) -> int: ...
    @property
    def restart_iteration(self) -> Optional[int]: ...
    @property
    def evaluations(self) -> int: ...
    @property
    def derivative_evaluations(self) -> int: ...
    @property
    def time_split(self) -> dict[str, float]: ...
    @property
    def elapsed_s(self) -> float: ...
    @property
    def at_rest_first(self) -> Optional[Literal["certified", "continued"]]: ...
    @property
    def starts(self) -> list[_StartSummary]: ...
    @property
    def log(self) -> list[_IterationRecord]: ...
    @property
    def evaluation(self) -> _GaitEvaluation: ...
    @property
    def certificate(self) -> Optional[_Certificate]: ...
    @property
    def basins(self) -> Optional[list[_Basin]]: ...
    @property
    def search_starts(self) -> Optional[list[_SearchStart]]: ...
    @property
    def pool_skipped(self) -> list[tuple[str, str]]: ...
    def worst_constraints(self, k: int = 5) -> list[tuple[str, _ConstraintPhase, float, float]]: ...
    def to_json(self) -> str: ...
    def __repr__(self) -> str: ...

def optimize(
    gait: _GaitNumber = 2,
    knee: Optional[_KneeKind] = None,
    speed_kmh: Optional[float] = None,
    model: Optional[Model] = None,
    start: Optional[NDArray[np.float64]] = None,
    starts: Optional[int] = None,
    max_iterations: int = 300,
    verbose: bool = False,
    screening: Optional[float] = None,
    at_rest_first: bool = True,
    derivatives: Literal["exact", "fd"] = "exact",
    search: bool = True,
    pool: Optional[Sequence[Union[str, os.PathLike[str], OptimizeResult]]] = None,
    samples: Optional[int] = None,
    siblings: bool = True,
    refine: bool = True,
) -> OptimizeResult: ...
def read_params(
    path: Union[str, os.PathLike[str]], gait: Gait
) -> tuple[NDArray[np.float64], Optional[NDArray[np.float64]]]: ...

class _SweepRow(TypedDict):
    gait: _GaitNumber
    knee: _KneeKind
    speed_kmh: float
    status: str
    success: bool
    feasible: bool
    criterion: float
    criterion_ds: float
    criterion_ss: float
    step_length: float
    duration: float
    duration_ds: float
    max_violation: float
    iterations: int
    warm: bool
    physical: bool
    max_violation_fine: float
    error: Optional[str]
    params: NDArray[np.float64]

def run_sweep_cases(
    gaits: Sequence[int],
    knees: Sequence[str],
    speeds_kmh: Sequence[float],
    model: Optional[Model] = None,
    starts: Optional[int] = None,
    starts_gait2: Optional[int] = None,
    max_iterations: int = 300,
    warm_start: bool = True,
    jobs: Optional[int] = None,
    at_rest_first: bool = True,
    derivatives: Literal["exact", "fd"] = "exact",
    journal: Optional[Union[str, os.PathLike[str]]] = None,
    resume: bool = False,
) -> list[_SweepRow]: ...

@final
class GaitNlp:
    def __new__(cls, gait: Gait, derivatives: Literal["exact", "fd"] = "exact") -> GaitNlp: ...
    @property
    def derivative_method(self) -> Literal["exact", "fd"]: ...
    @property
    def gait(self) -> Gait: ...
    @property
    def n(self) -> int: ...
    @property
    def n_ineq(self) -> int: ...
    @property
    def x0(self) -> NDArray[np.float64]: ...
    @property
    def chart_names(self) -> list[str]: ...
    @property
    def criterion_scale(self) -> float: ...
    def bounds(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]: ...
    def objective(self, x: NDArray[np.float64]) -> float: ...
    def constraints(self, x: NDArray[np.float64]) -> NDArray[np.float64]: ...
    def evaluate(self, x: NDArray[np.float64]) -> tuple[float, NDArray[np.float64]]: ...
    def gradient(self, x: NDArray[np.float64]) -> NDArray[np.float64]: ...
    def jacobian(self, x: NDArray[np.float64]) -> NDArray[np.float64]: ...
    def derivatives(
        self, x: NDArray[np.float64]
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]: ...
    def params(self, x: NDArray[np.float64]) -> NDArray[np.float64]: ...
    def x_from_params(self, params: NDArray[np.float64]) -> NDArray[np.float64]: ...
    def model_sensitivity(
        self, x: NDArray[np.float64], params: Optional[Sequence[str]] = None
    ) -> dict[str, Any]:
        """Exact derivatives of C_W, the constraints and the residuals at `x` with respect
        to model parameters (`"knee.a"` ... `"knee.d"`, `"knee.mass_b"`, `"knee.mass_d"`,
        `"foot.mass"`, `"shin.mass"`, `"thigh.mass"`, `"trunk.mass"`; default: all the knee
        has), the chart held fixed. Keys: params, criterion, criterion_gradient (p,),
        constraints, constraint_jacobian (n_ineq, p), residuals, residual_jacobian (r, p)."""
        ...
    def __repr__(self) -> str: ...
