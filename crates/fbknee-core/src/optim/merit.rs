//! ℓ1 exact-penalty merit function `phi(x; mu) = f + mu (|c_E|_1 + |c_I^+|_1)`,
//! its directional derivative along an SQP step, the penalty update
//! (N&W 18.36 together with `mu > |lambda|_inf`), and the Armijo test used
//! by the backtracking line search (N&W Algorithm 18.3).

use super::problem::Values;

/// Merit value at a point with values `v`.
pub(crate) fn merit(v: &Values, mu: f64) -> f64 {
    v.f + mu * v.l1_violation()
}

/// Upper bound on the directional derivative of the merit along `p`
/// (N&W 18.29, generalised to elastic steps):
/// `D = g'p + mu (V_lin(p) - V(x))`, where `V_lin` is the ℓ1 violation of the
/// linearised constraints at `p` (zero for a step of the ordinary QP).
pub(crate) fn directional_derivative(
    g_dot_p: f64,
    mu: f64,
    violation: f64,
    lin_violation: f64,
) -> f64 {
    g_dot_p + mu * (lin_violation - violation)
}

/// Penalty update. The lower bound is the larger of `|lambda|_inf`
/// (exactness) and the N&W 18.36 bound
/// `(g'p + 1/2 p'Hp) / ((1 - rho) (V - V_lin))` with `rho = 1/2`; the target
/// is `(1 + margin)` times it. Below the target `mu` is raised to it; above,
/// `mu` moves half-way down to it (Powell's rule), which keeps it above the
/// bound, so every step stays a descent direction of the merit.
pub(crate) fn update_penalty(
    mu: f64,
    lambda_inf: f64,
    g_dot_p: f64,
    p_h_p: f64,
    violation: f64,
    lin_violation: f64,
    margin: f64,
) -> f64 {
    let mut required = lambda_inf;
    let decrease = violation - lin_violation;
    if decrease > 1e-12 * violation.max(1.0) && decrease > 0.1 * violation {
        let num = g_dot_p + 0.5 * p_h_p;
        if num > 0.0 {
            required = required.max(num / (0.5 * decrease));
        }
    }
    if !required.is_finite() {
        return mu;
    }
    let target = required * (1.0 + margin);
    if mu < target {
        target
    } else {
        // Powell's relaxation (as in SLSQP): drift back toward the bound so
        // that one iterate with huge multipliers does not freeze the penalty.
        0.5 * (mu + target)
    }
}

/// Armijo sufficient decrease `phi_t <= phi_0 + eta alpha D`, with a
/// round-off allowance so that steps near convergence are not rejected
/// because of cancellation in `phi`.
pub(crate) fn armijo_ok(phi_trial: f64, phi0: f64, alpha: f64, d: f64, eta: f64) -> bool {
    let slack = 1e-14 * phi0.abs().max(1.0);
    phi_trial.is_finite() && phi_trial <= phi0 + eta * alpha * d.min(0.0) + slack
}
