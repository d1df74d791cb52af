"""Speed sweeps (paper Figs. 13 and 18): gait optimisations over every (gait, knee, speed).

``sweep(...)`` runs locally in one call into the core's ``run_sweep`` (threads, GIL
released), or, given a ``dask.distributed`` ``Client``, one task per (gait, knee) series
on the cluster's workers and then the sharing pass locally. Either way each series is
optimised sequentially along its speeds with warm starts and the rows then share basins,
exactly as the core does, so both give the same rows (bitwise identical parameters); only
the scheduling differs. Every check of the arguments is the core's (``SweepSpec.validate``,
through ``_fbknee._sweep_spec``), before any task goes to a cluster.
"""

from __future__ import annotations

import math

import numpy as np

from fbknee import _fbknee

KNEE_ORDER = ("crossed", "open", "revolute")

#: The speeds of Fig. 13: 1.0 to 4.0 km/h every 0.2 km/h.
FIG13_SPEEDS_KMH = tuple(round(1.0 + 0.2 * i, 12) for i in range(16))

_ROW_DTYPE = np.dtype(
    [
        ("gait", np.int64),
        ("knee", "U8"),
        ("speed_kmh", np.float64),
        ("status", "U20"),
        ("success", np.bool_),
        ("feasible", np.bool_),
        ("criterion", np.float64),
        ("criterion_ds", np.float64),
        ("criterion_ss", np.float64),
        ("step_length", np.float64),
        ("duration", np.float64),
        ("duration_ds", np.float64),
        ("max_violation", np.float64),
        ("iterations", np.int64),
        ("warm", np.bool_),
        ("origin", "U96"),
        ("round", np.int64),
        ("physical", np.bool_),
        ("max_violation_fine", np.float64),
    ]
)


def _row_key(row):
    # The speed itself, not a rounded integer key: sorting never fails (an integer key of
    # a huge speed overflows) and validated speeds differ by far more than round-off.
    return (row["gait"], KNEE_ORDER.index(row["knee"]), row["speed_kmh"])


def _invalid(field, value, reason):
    err = _fbknee.InvalidParameterError(f"invalid {field} = {value}: {reason}")
    err.field, err.value, err.reason = field, float(value), reason
    return err


def _unknown(what, value, expected):
    err = _fbknee.UnknownOptionError(
        f"unknown {what} `{value}`, expected one of: {expected}"
    )
    err.what, err.value, err.expected = what, str(value), expected
    return err


def _gait_numbers(gaits):
    """``gaits`` as a list of gait numbers: one number or an iterable of them; a value
    that is not an integer (``1.5``, ``True``, ``"1"``) is refused, not rounded."""
    if isinstance(gaits, (int, np.integer)) and not isinstance(gaits, (bool, np.bool_)):
        gaits = [gaits]
    out = []
    for g in gaits:
        # a boolean or a string is of the wrong type (as everywhere in the package); an
        # integer that is no gait an unknown option
        if isinstance(g, (bool, np.bool_, str, float, np.floating)) or not isinstance(
            g, (int, np.integer)
        ):
            raise TypeError(f"gaits: expected gait numbers (1, 2), got {type(g).__name__} {g!r}")
        if int(g) not in (1, 2):
            raise _unknown("gait", g, "1, 2")
        out.append(int(g))
    return out


def _flag(name, value):
    """A boolean option: True or False (numpy's too), nothing that merely converts to one
    (``"no"`` is truthy)."""
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    raise TypeError(f"{name}: expected True or False, got {type(value).__name__} {value!r}")


def _knee_names(knees):
    """``knees`` as a list of lower-case names: one name or an iterable of them (the core
    reads names case-insensitively, and so does a sweep on a cluster)."""
    if isinstance(knees, str):
        knees = [knees]
    out = []
    for k in knees:
        if not isinstance(k, str):
            raise _unknown("knee kind", k, ", ".join(KNEE_ORDER))
        out.append(k.strip().lower())
    return out


def _is_bool(v):
    return isinstance(v, (bool, np.bool_))


def _speeds(speeds_kmh):
    """``speeds_kmh`` as a list of floats: one number or a 1-D sequence of them. Strings
    and booleans are refused (TypeError), not converted; an integer beyond the float range
    is an InvalidParameterError naming its index."""
    if isinstance(speeds_kmh, (str, bytes)) or _is_bool(speeds_kmh):
        raise TypeError(
            f"speeds_kmh: expected a number or a sequence of numbers, got "
            f"{type(speeds_kmh).__name__}"
        )
    if np.ndim(speeds_kmh) == 0:
        speeds_kmh = [speeds_kmh]
    if not isinstance(speeds_kmh, np.ndarray):
        speeds_kmh = list(speeds_kmh)
        for i, v in enumerate(speeds_kmh):
            if isinstance(v, (str, bytes)) or _is_bool(v) or not isinstance(
                v, (int, float, np.integer, np.floating)
            ):
                raise TypeError(
                    f"speeds_kmh[{i}]: expected a number, got {type(v).__name__}"
                )
            try:
                float(v)
            except OverflowError:
                raise _invalid(f"speeds_kmh[{i}]", math.inf,
                               "too large for a float: a speed must be positive and "
                               "finite") from None
    elif speeds_kmh.dtype.kind not in "iuf":
        raise TypeError(f"speeds_kmh: expected an array of numbers, got dtype {speeds_kmh.dtype}")
    a = np.asarray(speeds_kmh, dtype=np.float64)
    if a.ndim > 1:
        raise _invalid("speeds_kmh", float(a.ndim), "must be one speed or a 1-D sequence "
                       f"of speeds, got an array of shape {a.shape}")
    return [float(v) for v in np.atleast_1d(a)]


def _run_series(spec_json):
    """One (gait, knee) series on a worker (its spec, model included, as JSON): its rows as
    journal lines, which the sharing pass reads back."""
    return _fbknee._run_sweep_spec(spec_json, 1, rows_json=True)


def to_array(rows):
    """Rows (dicts of ``sweep``) as a numpy structured array, without the parameters."""
    out = np.empty(len(rows), dtype=_ROW_DTYPE)
    for i, r in enumerate(rows):
        out[i] = tuple(r[name] for name in _ROW_DTYPE.names)
    return out


def sweep(
    gaits=(1,),
    knees=("crossed", "revolute"),
    speeds_kmh=FIG13_SPEEDS_KMH,
    model=None,
    starts=None,
    jobs=None,
    client=None,
    as_array=False,
    *,
    starts_gait2=None,
    max_iterations=300,
    warm_start=True,
    at_rest_first=True,
    derivatives="exact",
    share_basins=True,
    search=False,
    journal=None,
    resume=False,
):
    """Optimises a gait at every (gait, knee, speed) (the data of Figs. 13 and 18).

    - ``gaits``: gait numbers (1, 2); ``knees``: knee kinds (``"crossed"``, ``"open"``,
      ``"revolute"``, any case); ``speeds_kmh``: positive speeds in km/h, each once, in
      the order each series runs through them (default: 1.0 to 4.0 every 0.2); each of
      the three may also be a single value;
    - ``model``: a ``Model`` (default built-in), its knee kind replaced by each of
      ``knees``; ``starts``: starts per case (``starts_gait2`` for gait 2 when given;
      neither given: 1 for gait 1, 4 for gait 2, the CLI's default);
      ``max_iterations``: SQP iterations per start; ``warm_start``: start each speed from
      the previous speed's optimum when feasible; ``at_rest_first``: gait 2 with the
      impact heel-strike rows, optimise with the heel landing at rest first (as
      ``optimize``'s); ``derivatives``: ``"exact"`` (default) or ``"fd"`` (as
      ``optimize``'s);
    - ``share_basins``: after the series, the sharing pass (as ``fbknee sweep``; off with
      ``--no-share-basins``): every case is optimised again from the optima of its
      neighbours (the same series at the next lower and higher speed, the other knees at
      the same gait and speed), in rounds, until none improves; a case keeps a result
      that is feasible and lower. Each row says which start won (``origin``: ``"own"``,
      ``"from 2.4 km/h"``, ``"from revolute 2.2 km/h"``) and in which ``round`` (0: its
      own run);
    - ``search``: each case's own run is the basin-aware multistart (``fbknee sweep
      --search``; about 10x a run for gait 1, 20-100 s a gait-2 case) instead of one run;
    - ``jobs``: local threads (default every core; with a client, those of the sharing
      pass, which runs locally);
    - ``client``: a ``dask.distributed.Client``: one task per (gait, knee) series, each run
      on a worker (its spec, model included, sent as JSON), then the sharing pass here;
    - ``as_array``: return a numpy structured array (no ``params``) instead of dicts;
    - ``journal``: a sweep folder (str or path, created if needed) kept by the core as the
      CLI's ``fbknee sweep --out`` keeps it: ``sweep.json``, ``results.jsonl`` (every row
      appended as it finishes, so an interrupted sweep loses no finished case) and
      ``summary.csv``; ``resume``: continue the sweep in ``journal`` (started here or by
      ``fbknee sweep``), running only the cases its journal lacks. Local sweeps only
      (not with ``client``).

    Returns the rows sorted by (gait, knee in the order crossed/open/revolute, speed), as
    the sharing pass left them; the same rows, with bitwise identical ``params``, whatever
    ``jobs`` or ``client``.
    Raises UnknownOptionError / InvalidParameterError for bad input, BadFileError for a
    journal folder that cannot be started or resumed as asked (a journal with rows without
    ``resume``, nothing to resume, another model or settings).
    """
    gaits = _gait_numbers(gaits)
    knees = _knee_names(knees)
    speeds = _speeds(speeds_kmh)
    options = dict(
        starts=starts,
        starts_gait2=starts_gait2,
        max_iterations=max_iterations,
        warm_start=warm_start,
        at_rest_first=bool(at_rest_first),
        derivatives=derivatives,
        search=bool(search),
    )
    if journal is None and resume:
        raise _invalid("resume", 1.0, "resume needs the journal folder to resume")
    if client is not None and journal is not None:
        raise _invalid("journal", math.nan, "a journal is kept by a local sweep only, not "
                       "with a client")
    # The core checks everything (typed errors) before any work or task.
    spec_json, threads = _fbknee._sweep_spec(
        gaits, knees, speeds, model=model, jobs=jobs, share_basins=_flag("share_basins", share_basins),
        **options
    )
    if client is None:
        rows = _fbknee._run_sweep_spec(spec_json, threads, journal=journal,
                                       resume=bool(resume))
    else:
        if not (
            callable(getattr(client, "submit", None))
            and callable(getattr(client, "gather", None))
        ):
            raise TypeError(
                f"client: expected a dask.distributed.Client (with submit and gather), got "
                f"{type(client).__name__}"
            )
        series = [
            _fbknee._sweep_spec([g], [k], speeds, model=model, jobs=1, share_basins=False,
                                **options)[0]
            for g in gaits
            for k in knees
        ]
        futures = [client.submit(_run_series, spec, pure=False) for spec in series]
        done = [line for lines in client.gather(futures) for line in lines]
        # The series' rows taken as done: only the sharing pass runs here.
        rows = _fbknee._run_sweep_spec(spec_json, threads, done=done)
    rows.sort(key=_row_key)
    return to_array(rows) if as_array else rows
