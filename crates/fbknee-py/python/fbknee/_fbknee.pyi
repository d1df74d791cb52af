# Type stubs of the native module fbknee._fbknee; tests/python/test_stubs.py checks them
# against the module both ways (names, methods, properties, static methods, signatures).
# Names starting with `_` are typing helpers that exist only here.
import os
from typing import Any, Literal, Optional, TypedDict, Union, final

import numpy as np
from numpy.typing import NDArray

__version__: str

_KneeKind = Literal["crossed", "open", "revolute"]
_FourBarKind = Literal["crossed", "open"]
_MotorPlace = Literal["shin_b", "shin_a", "thigh_c", "thigh_d", "flexion"]
_SingularityKind = Literal["motor_dead_point", "assembly_limit"]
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
