# Type stubs of the native module fbknee._fbknee; tests/python/test_stubs.py checks them
# against the module both ways (names, methods, properties, static methods, signatures).
# Names starting with `_` are typing helpers that exist only here.
import os
from typing import Any, Literal, Optional, Sequence, TypedDict, Union, final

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

class FbkneeError(ValueError): ...

class InvalidParameterError(FbkneeError):
    field: str
    value: float
    reason: str

class ParseError(FbkneeError):
    format: str
    message: str

class IoError(FbkneeError, OSError):
    path: str
    message: str

class CannotAssembleError(FbkneeError):
    theta: float
    theta_deg: float

class OutOfReachError(FbkneeError):
    what: str
    value: float
    lo: float
    hi: float

class DimensionError(FbkneeError):
    what: str
    expected: int
    got: int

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
