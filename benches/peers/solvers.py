"""The three solvers of the peer comparison, on exactly one NLP.

The NLP is `fbknee.GaitNlp(fbknee.Gait(gait=g, knee=k, speed_kmh=v))`: scaled chart
variables `x`, start `nlp.x0`, bounds `nlp.bounds()`, objective `nlp.objective`
(`C_W = objective * nlp.criterion_scale`), constraints `nlp.constraints(x) <= 0`, their
derivatives `nlp.gradient` / `nlp.jacobian`. Those derivatives are exact by default
(`GaitNlp(gait, derivatives="exact")`: forward-mode AD through the Rust kernel, one dual
pass) -- the very derivatives our SQP uses, so every solver gets the same first-order
information at the same price; `derivatives="fd"` gives the old central finite
differences (computed in Rust, in parallel) for the reference rows.

- `run_slsqp`: `scipy.optimize.minimize(method="SLSQP")`, `ineq` constraints `-g >= 0`.
- `run_ipopt`: IPOPT through cyipopt, limited-memory (L-BFGS) Hessian.
- `run_casadi`: gait 1 only, the NLP rebuilt in CasADi (`casadi_gait1.py`) and solved by
  CasADi's bundled IPOPT with CasADi's exact first and second derivatives; its whole
  run (building the expressions and the solver, then solving) is timed.
- `run_ours`: `fbknee.optimize(..., starts=1, search=False, at_rest_first=False)`, whose internal
  problem is the same NLP throughout.
- `run_ours_default`: gait 2 only, `fbknee.optimize(..., starts=1, search=False)` with its default
  `at_rest_first=True`: the SQP first solves gait 2 with the heel landing at rest (a
  different constraint set on the way, docs/MODEL.md) and keeps that optimum where it is
  one of this NLP too; the returned point is judged on this NLP like every other.

Each returns a `Run` with the wall time of the solve, the evaluation counts the wrapper
saw (or the solver reported), the final `C_W`, the worst constraint `max(g(x))` and a
status string. The wrappers count *distinct* points: `GaitNlp` caches the last point's
values and derivatives, so `objective` then `constraints` at one point is one evaluation.
"""

from __future__ import annotations

import dataclasses
import time
from typing import Callable, Optional

import numpy as np

import fbknee

#: Feasibility tolerance used to call a point feasible (IPOPT's constr_viol_tol).
FEAS_TOL = 1e-6

#: Objective / constraint value returned to SLSQP where the gait cannot be evaluated
#: (e.g. a knee that cannot be assembled): a rejected, clearly infeasible point.
_BAD_F = 1e6
_BAD_G = 1e3


@dataclasses.dataclass
class Run:
    solver: str
    gait: int
    knee: str
    status: str
    success: bool
    wall_s: float
    f_evals: Optional[int]
    d_evals: Optional[int]
    iterations: Optional[int]
    criterion: float
    max_violation: float
    x: np.ndarray
    failed_evals: int = 0
    #: How the solver got its derivatives ("exact", "fd", or the CasADi peer's own).
    derivatives: str = "exact"
    #: CasADi only: seconds per stage of the whole run (`build`, `nlpsol`, `solve`) and
    #: the agreement of its model with `GaitNlp` at the start (`cw_rel`, `g_rel`).
    details: Optional[dict] = None
    #: Ours only: `(t, C_W, max g)` of every iterate, `t` the wall time at which the call
    #: had it, conservatively: the call's whole wall time minus the solver's time after
    #: that iterate (all set-up and finishing work is charged to every iterate).
    trace: Optional[list[tuple[float, float, float]]] = None
    #: All repeats of this row and solver (set by `run.py` on the first, which it keeps).
    runs: list["Run"] = dataclasses.field(default_factory=list)

    @property
    def feasible(self) -> bool:
        return self.max_violation <= FEAS_TOL


#: Gait 2's heel-strike rows for every solver (`run.py --heel-strike`): "impact" (SPEC
#: §10, the default model's) or "at_rest" (docs/MODEL.md).
HEEL_STRIKE = "impact"


def model_for(knee: str) -> fbknee.Model:
    """The default model of `knee` with `run.heel_strike = HEEL_STRIKE`."""
    d = fbknee.Model.default(knee).to_dict()
    d["run"]["heel_strike"] = HEEL_STRIKE
    return fbknee.Model.from_dict(d)


def make_nlp(gait: int, knee: str, speed_kmh: float = 2.2,
             derivatives: str = "exact") -> fbknee.GaitNlp:
    return fbknee.GaitNlp(fbknee.Gait(gait=gait, model=model_for(knee), speed_kmh=speed_kmh),
                          derivatives=derivatives)


class Counted:
    """Counting front end of a `GaitNlp` (distinct points only; the cache is the NLP's)."""

    def __init__(self, nlp: fbknee.GaitNlp):
        self.nlp = nlp
        self.n = nlp.n
        self.m = nlp.n_ineq
        self._vx: Optional[np.ndarray] = None
        self._dx: Optional[np.ndarray] = None
        self.f_evals = 0
        self.d_evals = 0
        self.failed = 0

    def _values(self, x: np.ndarray) -> tuple[float, np.ndarray]:
        x = np.ascontiguousarray(x, dtype=np.float64)
        if self._vx is None or not np.array_equal(x, self._vx):
            self.f_evals += 1
            self._vx = x.copy()
        return self.nlp.evaluate(x)

    def _derivs(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        x = np.ascontiguousarray(x, dtype=np.float64)
        if self._dx is None or not np.array_equal(x, self._dx):
            self.d_evals += 1
            self._dx = x.copy()
        return self.nlp.derivatives(x)

    def objective(self, x):
        return self._values(x)[0]

    def constraints(self, x):
        return self._values(x)[1]

    def gradient(self, x):
        return self._derivs(x)[0]

    def jacobian(self, x):
        return self._derivs(x)[1]


def _final(nlp: fbknee.GaitNlp, x: np.ndarray) -> tuple[float, float]:
    """`(C_W, max g)` at `x` (NaN, inf where the gait cannot be evaluated there)."""
    try:
        f, g = nlp.evaluate(np.ascontiguousarray(x, dtype=np.float64))
    except fbknee.FbkneeError:
        return float("nan"), float("inf")
    return f * nlp.criterion_scale, float(np.max(g))


def _label(solver: str, derivatives: str) -> str:
    return solver if derivatives == "exact" else f"{solver}, fd"


def run_slsqp(gait: int, knee: str, speed_kmh: float = 2.2, maxiter: int = 500,
              ftol: float = 1e-10, derivatives: str = "exact") -> Run:
    from scipy.optimize import Bounds, minimize

    nlp = make_nlp(gait, knee, speed_kmh, derivatives)
    c = Counted(nlp)
    lo, hi = nlp.bounds()

    def guard(fn: Callable, bad):
        def wrapped(x):
            try:
                return fn(x)
            except fbknee.FbkneeError:
                c.failed += 1
                return bad(x)
        return wrapped

    fun = guard(c.objective, lambda x: _BAD_F)
    jac = guard(c.gradient, lambda x: np.zeros(c.n))
    con = guard(lambda x: -c.constraints(x), lambda x: np.full(c.m, -_BAD_G))
    cjac = guard(lambda x: -c.jacobian(x), lambda x: np.zeros((c.m, c.n)))

    t0 = time.perf_counter()
    res = minimize(fun, nlp.x0, jac=jac, method="SLSQP", bounds=Bounds(lo, hi),
                   constraints=[{"type": "ineq", "fun": con, "jac": cjac}],
                   options={"maxiter": maxiter, "ftol": ftol})
    wall = time.perf_counter() - t0
    cw, viol = _final(nlp, res.x)
    return Run(_label("SLSQP", derivatives), gait, knee, f"{res.status}: {res.message}",
               bool(res.success), wall, c.f_evals, c.d_evals, int(res.nit), cw, viol,
               np.asarray(res.x), c.failed, derivatives=derivatives)


def run_ipopt(gait: int, knee: str, speed_kmh: float = 2.2, tol: float = 1e-6,
              constr_viol_tol: float = 1e-6, max_iter: int = 1000,
              extra_options: Optional[dict] = None, derivatives: str = "exact") -> Run:
    import cyipopt

    nlp = make_nlp(gait, knee, speed_kmh, derivatives)
    c = Counted(nlp)
    lo, hi = nlp.bounds()
    n, m = c.n, c.m
    rows, cols = np.unravel_index(np.arange(n * m), (m, n))

    class Problem:
        iterations = 0

        def _eval(self, fn, x):
            try:
                return fn(x)
            except fbknee.FbkneeError as e:  # IPOPT backtracks from a failed evaluation
                c.failed += 1
                raise cyipopt.CyIpoptEvaluationError(str(e)) from e

        def objective(self, x):
            return self._eval(c.objective, x)

        def gradient(self, x):
            return self._eval(c.gradient, x)

        def constraints(self, x):
            return self._eval(c.constraints, x)

        def jacobian(self, x):
            return self._eval(c.jacobian, x).ravel()

        def jacobianstructure(self):
            return rows, cols

        def intermediate(self, alg_mod, iter_count, *args):
            Problem.iterations = iter_count
            return True

    prob = cyipopt.Problem(n=n, m=m, problem_obj=Problem(), lb=lo, ub=hi,
                           cl=np.full(m, -float(cyipopt.INF)),  # -1e19: no lower bound
                           cu=np.zeros(m))
    for k, v in {"tol": tol, "constr_viol_tol": constr_viol_tol, "max_iter": max_iter,
                 "hessian_approximation": "limited-memory", "print_level": 0,
                 "sb": "yes", **(extra_options or {})}.items():
        prob.add_option(k, v)
    t0 = time.perf_counter()
    x, info = prob.solve(nlp.x0)
    wall = time.perf_counter() - t0
    cw, viol = _final(nlp, x)
    msg = info["status_msg"]
    msg = msg.decode() if isinstance(msg, bytes) else str(msg)
    return Run(_label("IPOPT", derivatives), gait, knee, f"{info['status']}: {msg}",
               info["status"] in (0, 1), wall, c.f_evals, c.d_evals, Problem.iterations, cw,
               viol, np.asarray(x), c.failed, derivatives=derivatives)


def run_casadi(gait: int, knee: str, speed_kmh: float = 2.2, mode: str = "sx",
               tol: float = 1e-6, constr_viol_tol: float = 1e-6,
               max_iter: int = 1000) -> Optional[Run]:
    """Gait 1 in CasADi, solved by CasADi's IPOPT (exact Hessian); None for gait 2.

    Timed as a whole run: building the expressions (`casadi_gait1.Gait1Casadi`, which
    also builds fbknee's `GaitNlp` for the start, bounds and scales: a few ms), creating
    the solver (`nlpsol`, where CasADi builds its derivative functions) and solving. The
    model's agreement with `GaitNlp` at the start is checked outside the timing.
    Counts: `f evals` are CasADi's constraint evaluations (`n_call_nlp_g`), `derivative
    evals` its constraint-Jacobian evaluations (`n_call_nlp_jac_g`; Hessians of the
    Lagrangian in `details`).
    """
    if gait != 1:
        return None
    import casadi_gait1

    t0 = time.perf_counter()
    peer = casadi_gait1.Gait1Casadi(model=model_for(knee), speed_kmh=speed_kmh, mode=mode)
    t1 = time.perf_counter()
    solver = peer.solver({"tol": tol, "constr_viol_tol": constr_viol_tol,
                          "max_iter": max_iter})
    t2 = time.perf_counter()
    lo, hi = peer.nlp.bounds()
    sol = solver(x0=peer.nlp.x0, lbx=lo, ubx=hi, lbg=-np.inf, ubg=0.0)
    t3 = time.perf_counter()
    st = solver.stats()
    x = np.asarray(sol["x"]).ravel()
    cw, viol = _final(peer.nlp, x)
    agree = peer.check(peer.nlp.x0)
    details = {"build": t1 - t0, "nlpsol": t2 - t1, "solve": t3 - t2,
               "hess_evals": int(st.get("n_call_nlp_hess_l", 0)),
               "cw_rel": agree["cw_rel"], "g_rel": agree["g_rel"]}
    name = "CasADi + IPOPT (SX)" if mode == "sx" else "CasADi + IPOPT (MX, map)"
    return Run(name, gait, knee, f"{st['return_status']}", bool(st["success"]), t3 - t0,
               int(st.get("n_call_nlp_g", 0)), int(st.get("n_call_nlp_jac_g", 0)),
               int(st["iter_count"]), cw, viol, x, derivatives="CasADi exact (Hessian too)",
               details=details)


def chart_scale(names: list[str]) -> np.ndarray:
    """The scale of each chart variable (scaled x = chart / scale), as docs/MODEL.md
    documents it: angles 0.1 rad, velocities 1 rad/s, T_DS 0.05 s, d0, d1, d2 50, 500,
    5000."""
    def one(n: str) -> float:
        if n.startswith("qd"):
            return 1.0
        return {"T_DS": 0.05, "d0": 50.0, "d1": 500.0, "d2": 5000.0}.get(n, 0.1)
    return np.array([one(n) for n in names])


def time_to(trace: list[tuple[float, float, float]], target: float,
            rtol: float = 1e-6) -> Optional[tuple[float, int]]:
    """`(t, k)` of the first iterate `k` of `trace` that is feasible (`max g <= FEAS_TOL`)
    with `C_W <= target (1 + rtol)`, or None."""
    for k, (t, cw, viol) in enumerate(trace):
        if viol <= FEAS_TOL and cw <= target * (1 + rtol):
            return t, k
    return None


def ours_point(nlp: fbknee.GaitNlp, r: fbknee.OptimizeResult) -> np.ndarray:
    """Our optimum in the NLP's scaled variables, from the result's chart.

    Not `nlp.x_from_params(r.params)`: the public parameters are a singular chart at a
    straight knee (SPEC §9), and the optimum has one (theta2(T) ~ 5e-12 for gait 1,
    revolute): the round trip params -> chart moves that flexion to ~4e-7 rad and the
    constraints by ~2e-8. The well-conditioned entries of that round trip confirm the scale.
    """
    s = chart_scale(r.chart_names)
    assert list(r.chart_names) == list(nlp.chart_names)
    x = np.asarray(r.chart) / s
    x_rt = nlp.x_from_params(r.params)
    ok = np.abs(x_rt - x) <= 1e-6 * np.maximum(1.0, np.abs(x))
    assert ok.sum() >= len(x) - 3, f"chart scale disagrees with the NLP's: {x} vs {x_rt}"
    return x


def run_ours(gait: int, knee: str, speed_kmh: float = 2.2,
             at_rest_first: bool = False) -> Run:
    nlp = make_nlp(gait, knee, speed_kmh)
    t0 = time.perf_counter()
    r = fbknee.optimize(
        gait=gait, model=model_for(knee), speed_kmh=speed_kmh, starts=1, search=False,
        at_rest_first=at_rest_first, derivatives="exact",
    )
    wall = time.perf_counter() - t0
    x = ours_point(nlp, r)
    cw, viol = _final(nlp, x)
    trace = None
    if r.at_rest_first is None:
        # The log's iterates are this NLP's (with at rest first they are the at-rest
        # problem's, whose violations are not this NLP's: no trace then).
        log = r.log
        t_last = log[-1]["elapsed_s"]
        trace = [(wall - (t_last - it["elapsed_s"]), it["objective"] * nlp.criterion_scale,
                  it["max_violation"]) for it in log]
    name = "fbknee SQP" if not at_rest_first else "fbknee SQP, at rest first"
    status = r.status if r.at_rest_first is None else f"{r.status} ({r.at_rest_first})"
    # `evaluations` are the SQP's gait evaluations (line searches); the derivative passes
    # (gradient and Jacobian at one point) are counted apart.
    return Run(name, gait, knee, status, bool(r.success), wall, int(r.evaluations),
               int(r.derivative_evaluations), int(r.iterations), cw, viol, x, trace=trace)


def run_ours_default(gait: int, knee: str, speed_kmh: float = 2.2) -> Optional[Run]:
    """`fbknee.optimize`'s default on gait 2 (at rest first); None for gait 1, where it is
    `run_ours`."""
    if gait != 2:
        return None
    return run_ours(gait, knee, speed_kmh, at_rest_first=True)


SOLVERS: dict[str, Callable[..., Optional[Run]]] = {
    "slsqp": run_slsqp,
    "slsqp-fd": lambda g, k, **kw: run_slsqp(g, k, derivatives="fd", **kw),
    "ipopt": run_ipopt,
    "ipopt-fd": lambda g, k, **kw: run_ipopt(g, k, derivatives="fd", **kw),
    "casadi": run_casadi,
    "casadi-mx": lambda g, k, **kw: run_casadi(g, k, mode="mx", **kw),
    "ours": run_ours,
    "ours-default": run_ours_default,
}
