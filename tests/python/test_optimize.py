"""fbknee.optimize, OptimizeResult and GaitNlp, on gait 1 but for two cut-short or one-start
gait-2 runs (a few seconds in release): convergence below the start's criterion, a run cut
short, the default search (its certificate and basins, `pool=` from results and files,
`samples=`), `read_params`, the NLP's values, derivatives and shapes against Gait.evaluate
and numpy differences, and scipy's SLSQP on it. Tests of one start pass `search=False`."""

import ast
import inspect
import json

import numpy as np
import pytest

import fbknee
from test_stubs import stub_params, stub_top_level


@pytest.fixture(scope="module")
def gait():
    return fbknee.Gait(1, knee="crossed")


@pytest.fixture(scope="module")
def result():
    return fbknee.optimize(gait=1, knee="crossed", search=False)


@pytest.fixture(scope="module")
def searched():
    return fbknee.optimize(gait=1, knee="crossed")


@pytest.fixture(scope="module")
def nlp(gait):
    return fbknee.GaitNlp(gait)


# --- optimize ----------------------------------------------------------------------------


def test_gait1_converges_below_the_start(gait, result):
    assert result.status == "converged" and result.success and result.feasible
    start = gait.evaluate(gait.initial_guess())["criterion"]
    assert result.criterion < start
    assert result.iterations > 0 and result.evaluations > 0 and result.elapsed_s > 0
    # one derivative pass at the start and at every accepted iterate, none at a rejected
    # trial point (and so in each round of the refinement between the samples)
    f = result.refinement
    assert f is not None and f["holds"] and f["rounds"] >= 1
    assert result.derivative_evaluations == result.iterations + 1 + f["iterations"] + f["rounds"]
    assert result.physical and result.physics["physical"]
    assert result.physics["max_position_jump"] <= 1e-9
    assert result.physics["energy_residual_relative"] <= 1e-6
    assert "converged" in repr(result)
    # converged in the main run: no restart, one log record per pass, the last at the count
    assert result.restart_iteration is None
    assert result.log[-1]["iteration"] == result.iterations


def test_result_point_reproduces_its_evaluation(gait, result):
    p = result.params
    assert p.shape == (16,) and p.dtype == np.float64
    e = gait.evaluate(p)
    assert e["criterion"] == pytest.approx(result.criterion, rel=1e-6)
    assert e["max_violation"] <= 1e-6 and e["feasible"]
    ev = result.evaluation
    assert ev["criterion"] == result.criterion and ev["feasible"]
    np.testing.assert_array_equal(ev["params"], p)
    assert ev["x"].shape == e["x"].shape
    assert result.chart.shape == (16,) and len(result.chart_names) == 16


def test_evaluate_chart_reproduces_the_result_and_keeps_a_knee_past_the_fold(gait, result):
    e = gait.evaluate_chart(result.chart)
    assert e["criterion"] == pytest.approx(result.criterion, rel=1e-12)
    if result.params_reproduce:
        np.testing.assert_allclose(e["params"], result.params, rtol=0, atol=1e-12)
    # the rear knee at heel strike just past the crossed knee's fold (~0.0056 rad): the
    # public parameters of that chart mean the mirrored flexion, so they evaluate another
    # gait; the chart evaluates the one asked for
    i = list(result.chart_names).index("theta2(T)")
    z = result.chart.copy()
    z[i] = 0.008
    past = gait.evaluate_chart(z)
    mirrored = gait.evaluate(past["params"])
    assert abs(past["criterion"] - mirrored["criterion"]) > 1e-3 * past["criterion"]
    assert past["x"][-1] != pytest.approx(mirrored["x"][-1], abs=1e-6)
    with pytest.raises(fbknee.DimensionError, match="chart"):
        gait.evaluate_chart(result.chart[:3])
    z[0] = np.nan
    with pytest.raises(fbknee.NotFiniteError, match="chart"):
        gait.evaluate_chart(z)


def test_starts_log_and_worst_constraints(result):
    (s,) = result.starts
    assert s["start"] == 0 and s["status"] == "converged"
    # the start's own optimum, at the samples; the result is it refined between them
    assert s["criterion"] == result.refinement["criterion_before"]
    assert result.criterion == result.refinement["criterion_after"]
    assert s["criterion"] == pytest.approx(result.criterion, rel=5e-3)
    assert s["iterations"] == result.iterations
    log = result.log
    assert log[0]["iteration"] == 0 and log[0]["objective"] == pytest.approx(1.0)
    assert set(log[0]) >= {"iteration", "objective", "max_violation", "step_norm", "kkt", "merit"}
    assert log[-1]["objective"] < log[0]["objective"]
    assert log[-1]["max_violation"] <= 1e-6
    # each iterate's time: from the solver's start, in order, within the whole call
    t = [r["elapsed_s"] for r in log]
    assert t[0] > 0 and all(a <= b for a, b in zip(t, t[1:])) and t[-1] <= result.elapsed_s
    worst = result.worst_constraints(3)
    assert len(worst) == 3 and worst[0][3] >= worst[1][3] >= worst[2][3]
    assert worst[0][3] == pytest.approx(result.evaluation["max_violation"])


def test_to_json_parses(result):
    d = json.loads(result.to_json())
    assert d["status"] == "converged" and d["success"] is True
    assert d["criterion"] == pytest.approx(result.criterion)
    np.testing.assert_allclose(d["params"], result.params)
    assert len(d["record"]["samples"]) == len(result.evaluation["t"])


def test_a_run_cut_short_still_returns_its_point(gait):
    r = fbknee.optimize(gait=1, knee="crossed", max_iterations=3, search=False)
    assert r.status == "max_iterations" and not r.success
    assert r.iterations == 3 and len(r.log) == 4
    assert np.isfinite(r.params).all() and np.isfinite(r.criterion)
    e = r.evaluation
    assert e["criterion"] == r.criterion and e["feasible"] == r.feasible
    assert gait.evaluate(r.params)["criterion"] == pytest.approx(r.criterion, rel=1e-6)
    assert json.loads(r.to_json())["status"] == "max_iterations"


def test_optimize_takes_a_start_and_checks_its_input(gait):
    p = gait.initial_guess()
    r = fbknee.optimize(gait=1, start=p, max_iterations=1, search=False)
    assert r.status == "max_iterations" and r.log[0]["objective"] == pytest.approx(1.0)
    with pytest.raises(fbknee.DimensionError):
        fbknee.optimize(gait=1, start=p[:3], max_iterations=1)
    with pytest.raises(fbknee.InvalidParameterError) as info:
        fbknee.optimize(gait=1, max_iterations=0)
    assert info.value.field == "max_iterations"
    with pytest.raises(fbknee.InvalidParameterError) as info:
        fbknee.optimize(gait=1, starts=0)
    assert info.value.field == "starts"
    with pytest.raises(fbknee.UnknownOptionError):
        fbknee.optimize(gait=3)
    with pytest.raises(fbknee.UnknownOptionError):
        fbknee.optimize(gait=1, knee="bent")
    for bad in (0.0, -1.0, float("nan")):
        with pytest.raises(fbknee.InvalidParameterError) as info:
            fbknee.optimize(gait=1, screening=bad, max_iterations=1)
        assert info.value.field == "screening"


def test_optimize_uses_the_models_knee_speed_and_heel_strike():
    # knee and speed_kmh default to the model's (they used to default to "crossed" and
    # 2.2, silently replacing a given model's knee)
    d = fbknee.Model.default("revolute").to_dict()
    d["run"]["speed_kmh"] = 3.0
    m = fbknee.Model.from_dict(d)
    r = fbknee.optimize(gait=1, model=m, max_iterations=1, search=False)
    g = fbknee.Gait(gait=1, model=m)
    assert g.knee == "revolute" and g.speed_kmh == pytest.approx(3.0)
    assert r.evaluation["knee"] == "revolute"
    assert r.evaluation["speed_kmh"] == pytest.approx(3.0)
    assert r.evaluation["criterion"] == pytest.approx(g.evaluate(r.params)["criterion"])
    # an explicit knee or speed still wins over the model's
    r2 = fbknee.optimize(
        gait=1, model=m, knee="crossed", speed_kmh=2.2, max_iterations=1, search=False
    )
    assert r2.evaluation["knee"] == "crossed"
    assert r2.evaluation["speed_kmh"] == pytest.approx(2.2)
    # the model's run.heel_strike reaches gait 2's rows
    d["run"]["heel_strike"] = "at_rest"
    r3 = fbknee.optimize(
        gait=2, model=fbknee.Model.from_dict(d), max_iterations=1, search=False
    )
    rest = fbknee.Gait(gait=2, model=fbknee.Model.from_dict(d))
    assert len(r3.evaluation["constraints"]) == rest.n_constraints
    assert rest.n_constraints == fbknee.Gait(gait=2, knee="revolute").n_constraints - 3


def test_at_rest_first_is_judged_on_the_impact_rows():
    # gait 2 crossed at 2.2 km/h: the at-rest optimum is kept, its evaluation is the
    # impact rows' (their count, all satisfied, a landing at rest the only admissible one)
    # at_rest_first=True by default; one start, without the search
    r = fbknee.optimize(gait=2, knee="crossed", starts=1, search=False)
    g = fbknee.Gait(gait=2, knee="crossed")
    assert r.at_rest_first == "certified" and r.success and r.feasible
    ev = r.evaluation
    assert len(ev["constraints"]) == g.n_constraints
    assert ev["max_violation"] <= 1e-6
    assert ev["heel_strike_cone"]["only_at_rest"]
    assert ev["criterion"] == pytest.approx(g.evaluate_chart(r.chart)["criterion"], rel=1e-12)
    names = [n for n, _, _ in g.constraint_names(r.params)]
    assert "heel_impact.flat1_friction+" in names
    # cut short, the at-rest point violates the impact rows: continued on them
    short = fbknee.optimize(gait=2, knee="crossed", max_iterations=1, search=False)
    assert short.at_rest_first == "continued"
    # switched off, or gait 1: None
    off = fbknee.optimize(
        gait=2, knee="crossed", max_iterations=1, at_rest_first=False, search=False
    )
    assert off.at_rest_first is None
    assert fbknee.optimize(gait=1, max_iterations=1, search=False).at_rest_first is None


def test_screening_does_not_change_the_gait1_optimum():
    # Screening only saves work on gait 1: every row in every QP reaches the same optimum.
    a = fbknee.optimize(gait=1, knee="revolute", search=False)
    b = fbknee.optimize(gait=1, knee="revolute", screening=float("inf"), search=False)
    assert a.success and b.success
    assert a.criterion == pytest.approx(b.criterion, rel=1e-6)


def test_optimize_signature_matches_the_stub():
    fn = stub_top_level()["optimize"]
    assert stub_params(fn) == list(inspect.signature(fbknee.optimize).parameters)
    defaults = [ast.literal_eval(d) for d in fn.args.defaults]
    real = [p.default for p in inspect.signature(fbknee.optimize).parameters.values()]
    assert defaults == real
    assert len(inspect.getdoc(fbknee.optimize)) > 40


# --- the search (the default) --------------------------------------------------------------


def test_the_default_search_reports_its_basins(searched, result):
    c = searched.certificate
    assert result.certificate is None and result.basins is None and result.search_starts is None
    assert c["starts_run"] == len(searched.search_starts) >= 2
    assert c["distinct_optima"] == len(searched.basins) >= 1
    assert c["best_reached_once"] == (c["best_reached"] == 1)
    assert c["flexion_names"] == ["theta1(T)", "theta2(T)"] and not c["interrupted"]
    best = searched.basins[0]
    assert best["best_start"] == c["best_start"] and best["physical"]
    # the leading basin refined between the samples is the result
    assert best["refined_criterion"] == searched.criterion
    assert best["criterion"] == searched.refinement["criterion_before"]
    assert all(b["refined_criterion"] is None for b in searched.basins[1:]
               if b["criterion"] >= searched.criterion)
    assert best["chart"].dtype == np.float64 and best["params"].shape == (16,)
    assert best["t_ds"] is None and set(best["branches"]) <= {"extended", "flexed"}
    assert sum(b["reached"] for b in searched.basins) == c["starts_finished"]
    starts = searched.search_starts
    assert starts[0]["origin"] == "built-in" and starts[0]["pool_source"] is None
    # start 0 is the one-start run, bit for bit (at the samples), and the search never ends
    # above it
    assert starts[0]["criterion"] == result.refinement["criterion_before"]
    assert best["criterion"] <= starts[0]["criterion"]
    assert searched.criterion <= result.criterion * (1 + 1e-9)
    assert {s["outcome"] for s in starts} <= {"finished", "cut", "failed", "unphysical"}


def test_a_pool_of_results_and_files(tmp_path, searched):
    # an earlier result, a result file of a run cut short, and a file of the other gait
    short = fbknee.optimize(gait=1, knee="crossed", max_iterations=2, search=False)
    path = tmp_path / "r.json"
    path.write_text(json.dumps({"gait": 1, "params": list(short.params),
                                "result": {"chart": list(short.chart)}}))
    (tmp_path / "other.json").write_text(json.dumps({"gait": 2, "params": [1.0]}))
    r = fbknee.optimize(gait=1, knee="crossed", max_iterations=2, pool=[searched, tmp_path])
    sources = [s["pool_source"] for s in r.search_starts if s["pool_source"]]
    assert sources == ["pool[0] (OptimizeResult)", str(path)]
    (skipped,) = r.pool_skipped
    assert skipped[0] == str(tmp_path / "other.json") and "for gait 2" in skipped[1]
    with pytest.raises(fbknee.IoError):
        fbknee.optimize(gait=1, pool=[tmp_path / "missing.json"], max_iterations=1)
    with pytest.raises(fbknee.InvalidParameterError) as info:
        fbknee.optimize(gait=1, pool=[path], search=False)
    assert info.value.field == "pool"
    with pytest.raises(fbknee.InvalidParameterError):
        fbknee.optimize(gait=1, pool=str(path))


def test_ctrl_c_stops_the_search_and_keeps_its_best_point():
    import os
    import signal
    import threading

    # SIGINT while the starts run (a gait-1 search takes a second or more)
    timer = threading.Timer(0.3, os.kill, (os.getpid(), signal.SIGINT))
    timer.start()
    try:
        with pytest.raises(KeyboardInterrupt) as e:
            fbknee.optimize(gait=1, knee="crossed")
    finally:
        timer.cancel()
    r = e.value.result
    c = r.certificate
    assert c["interrupted"] and np.isfinite(r.params).all() and np.isfinite(r.criterion)
    starts = r.search_starts
    assert starts[0]["outcome"] == "finished"
    # no start is cut after the request; those not begun by then did not run
    for s in starts:
        assert s["outcome"] != "cut"
        if s["outcome"] == "failed":
            assert "interrupted" in s["error"]
    assert c["starts_finished"] == sum(b["reached"] for b in r.basins)


def test_samples_follow_the_cores_rule():
    r = fbknee.optimize(gait=2, samples=12, max_iterations=1, search=False, starts=1)
    g = fbknee.Gait(2, samples=12)
    assert (g.samples, g.samples_ds) == (12, 4)
    assert len(r.evaluation["constraints"]) == g.n_constraints
    assert r.evaluation["t"].shape == g.evaluate(r.params)["t"].shape
    with pytest.raises(fbknee.InvalidParameterError) as info:
        fbknee.optimize(gait=1, samples=10, max_iterations=1)
    assert info.value.field == "samples"


def test_read_params_reads_result_files(tmp_path, gait, result):
    path = tmp_path / "r.json"
    path.write_text(json.dumps({"gait": 1, "params": list(result.params),
                                "result": {"chart": list(result.chart)}}))
    params, chart = fbknee.read_params(path, gait)
    np.testing.assert_array_equal(params, result.params)
    np.testing.assert_array_equal(chart, result.chart)
    plain = tmp_path / "p.json"
    plain.write_text(json.dumps(list(result.params)))
    params, chart = fbknee.read_params(str(plain), gait)
    assert chart is None and params.shape == (16,)
    plain.write_text("[1, 2]")
    with pytest.raises(fbknee.BadFileError, match="2 parameters, but gait 1 takes 16"):
        fbknee.read_params(plain, gait)
    with pytest.raises(fbknee.IoError):
        fbknee.read_params(tmp_path / "missing.json", gait)


# --- GaitNlp -----------------------------------------------------------------------------


def test_nlp_shapes(gait, nlp):
    assert (nlp.n, nlp.n_ineq) == (16, gait.n_constraints)
    assert nlp.gait.gait == 1 and len(nlp.chart_names) == nlp.n
    lo, hi = nlp.bounds()
    assert lo.shape == hi.shape == (nlp.n,) and lo.dtype == np.float64
    x0 = nlp.x0
    assert x0.shape == (nlp.n,) and np.all(lo <= x0) and np.all(x0 <= hi)
    f, g = nlp.evaluate(x0)
    assert f == nlp.objective(x0) and g.shape == (nlp.n_ineq,)
    np.testing.assert_array_equal(g, nlp.constraints(x0))
    assert nlp.gradient(x0).shape == (nlp.n,)
    assert nlp.jacobian(x0).shape == (nlp.n_ineq, nlp.n)
    grad, jac = nlp.derivatives(x0)
    np.testing.assert_array_equal(grad, nlp.gradient(x0))
    np.testing.assert_array_equal(jac, nlp.jacobian(x0))


def test_nlp_start_is_the_gaits(gait, nlp):
    np.testing.assert_allclose(nlp.params(nlp.x0), gait.initial_guess(), atol=1e-12)
    np.testing.assert_allclose(nlp.x_from_params(gait.initial_guess()), nlp.x0, atol=1e-12)
    # The objective is scaled by the start's criterion.
    assert nlp.objective(nlp.x0) == pytest.approx(1.0, rel=1e-12)


def test_nlp_values_are_the_gaits(gait, nlp, result):
    for x in (nlp.x0, nlp.x_from_params(result.params)):
        e = gait.evaluate(nlp.params(x))
        f, g = nlp.evaluate(x)
        assert f * nlp.criterion_scale == pytest.approx(e["criterion"], rel=1e-6)
        np.testing.assert_allclose(g, e["constraints"], rtol=1e-6, atol=1e-8)


def test_nlp_gradient_and_jacobian_against_numpy_differences(nlp):
    x0 = nlp.x0
    grad, jac = nlp.derivatives(x0)
    h = 1e-5
    for j in (0, 3, 7, 15):
        e = np.zeros(nlp.n)
        e[j] = h
        fp, gp = nlp.evaluate(x0 + e)
        fm, gm = nlp.evaluate(x0 - e)
        assert grad[j] == pytest.approx((fp - fm) / (2 * h), rel=1e-4, abs=1e-7)
        np.testing.assert_allclose(jac[:, j], (gp - gm) / (2 * h), rtol=1e-4, atol=1e-6)


def test_nlp_bad_points_raise_typed_errors(nlp):
    x0 = nlp.x0
    with pytest.raises(fbknee.DimensionError):
        nlp.objective(x0[:3])
    with pytest.raises(fbknee.DimensionError):
        nlp.constraints(list(x0))
    y = x0.copy()
    y[1] = np.nan
    with pytest.raises(fbknee.NotFiniteError):
        nlp.jacobian(y)
    # A negative swing-knee flexion at the end of the step cannot be reached.
    y = x0.copy()
    y[2] = -14.0
    for call in (nlp.objective, nlp.constraints, nlp.evaluate, nlp.gradient, nlp.params):
        with pytest.raises(fbknee.FbkneeError):
            call(y)
    with pytest.raises(fbknee.OutOfReachError):
        nlp.objective(y)


def test_scipy_slsqp_runs_on_the_nlp(nlp):
    scipy_optimize = pytest.importorskip("scipy.optimize")
    lo, hi = nlp.bounds()
    res = scipy_optimize.minimize(
        nlp.objective,
        nlp.x0,
        jac=nlp.gradient,
        method="SLSQP",
        bounds=scipy_optimize.Bounds(lo, hi),
        constraints=[{
            "type": "ineq",
            "fun": lambda x: -nlp.constraints(x),
            "jac": lambda x: -nlp.jacobian(x),
        }],
        options={"maxiter": 5},
    )
    assert res.x.shape == (nlp.n,) and np.isfinite(res.x).all()
    assert res.nit <= 5
    f, g = nlp.evaluate(res.x)
    assert np.isfinite(f) and g.shape == (nlp.n_ineq,)


# --- derivatives ---------------------------------------------------------------------------


def test_exact_derivatives_agree_with_finite_differences(gait):
    exact = fbknee.GaitNlp(gait)
    fd = fbknee.GaitNlp(gait, derivatives="fd")
    assert exact.derivative_method == "exact" and fd.derivative_method == "fd"
    x = exact.x0
    ge, je = exact.derivatives(x)
    gf, jf = fd.derivatives(x)
    assert np.max(np.abs(ge - gf)) <= 1e-5 * np.max(np.abs(gf))
    scale = np.maximum(np.max(np.abs(jf), axis=1, keepdims=True), 1e-8)
    assert np.max(np.abs(je - jf) / scale) < 1e-4
    # pickling keeps the method
    import pickle

    assert pickle.loads(pickle.dumps(fd)).derivative_method == "fd"


def test_optimize_with_either_derivatives_reaches_the_same_gait1_optimum():
    a = fbknee.optimize(gait=1, knee="crossed", derivatives="exact", search=False)
    b = fbknee.optimize(gait=1, knee="crossed", derivatives="fd", search=False)
    assert a.success and b.success
    assert abs(a.criterion - b.criterion) <= 1e-6 * b.criterion


def test_unknown_derivative_methods_are_refused(gait):
    with pytest.raises(fbknee.UnknownOptionError):
        fbknee.GaitNlp(gait, derivatives="symbolic")
    with pytest.raises(fbknee.UnknownOptionError):
        fbknee.optimize(gait=1, derivatives="symbolic", max_iterations=1)


def test_the_time_split_adds_up(result):
    t = result.time_split
    assert set(t) == {"derivatives", "evaluations", "qp", "other"}
    assert all(v >= 0.0 for v in t.values())
    # one start, no threads: the parts are the SQP runs' wall time, within the whole run's
    assert sum(t.values()) <= result.elapsed_s * 1.05 + 1e-3
    assert t["derivatives"] > 0.0 and t["qp"] > 0.0


def test_every_result_proves_its_physics_and_holds_between_the_samples(result):
    # the record's invariants, the same in the result and its record dict
    p = result.physics
    assert result.physical and p["physical"] and p["failures"] == []
    assert len(p["boundaries"]) == 2  # gait 1: the impact, the next step
    assert max(b["position"] for b in p["boundaries"]) <= 1e-9
    assert max(b["velocity"] for b in p["boundaries"]) <= 1e-9
    assert abs(p["energy_residual"]) <= 1e-6 * p["positive_work"]
    assert p["energy_residual"] == pytest.approx(p["impact_losses"] - p["work"], abs=1e-12)
    assert abs(p["closure_gap"]) <= 1e-9 and p["grid_factor"] == 4
    assert p["criterion_fine"] == pytest.approx(result.criterion, rel=1e-3)
    # refined between the samples: the 4x grid holds; without it, it does not
    f = result.refinement
    assert f["holds"] and f["max_violation_fine_after"] <= 1e-6 < f["max_violation_fine_before"]
    plain = fbknee.optimize(gait=1, knee="crossed", search=False, refine=False)
    assert plain.refinement is None and plain.physical
    assert plain.criterion == f["criterion_before"]
    with pytest.raises(TypeError):
        fbknee.optimize(gait=1, search=False, refine="no")
