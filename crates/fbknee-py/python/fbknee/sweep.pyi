import os
from typing import Any, Literal, Optional, Sequence, TypedDict

import numpy as np
from numpy.typing import NDArray

from fbknee._fbknee import Model

_KneeKind = Literal["crossed", "open", "revolute"]

KNEE_ORDER: tuple[str, str, str]
FIG13_SPEEDS_KMH: tuple[float, ...]

class SweepRowDict(TypedDict):
    gait: int
    knee: str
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
    origin: str
    round: int
    error: Optional[str]
    params: NDArray[np.float64]

def to_array(rows: Sequence[SweepRowDict]) -> NDArray[np.void]:
    """Rows as a numpy structured array, without the parameters."""

def sweep(
    gaits: int | Sequence[int] = (1,),
    knees: str | Sequence[str] = ("crossed", "revolute"),
    speeds_kmh: float | Sequence[float] | NDArray[np.float64] = ...,
    model: Optional[Model] = None,
    starts: Optional[int] = None,
    jobs: Optional[int] = None,
    client: Any = None,
    as_array: bool = False,
    *,
    starts_gait2: Optional[int] = None,
    max_iterations: int = 300,
    warm_start: bool = True,
    at_rest_first: bool = True,
    derivatives: Literal["exact", "fd"] = "exact",
    share_basins: bool = True,
    search: bool = False,
    journal: Optional[str | os.PathLike[str]] = None,
    resume: bool = False,
) -> Any:
    """Optimises a gait at every (gait, knee, speed); see ``fbknee.sweep.sweep``."""
