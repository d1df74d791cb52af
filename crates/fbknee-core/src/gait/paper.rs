//! The paper's two numerical parameter vectors (its §6, both at 2.2 km/h), and how they
//! are read into our public parameters.
//!
//! **Gait 1** (Eq. (44)) is in the paper's Eq. (37) order, which is our order: it is used
//! as published ([`PAPER_GAIT1`]).
//!
//! **Gait 2** has 30 values where the paper's Eq. (38) lists 29 names. Read in Eq. (38)'s
//! order, 25 entries are unambiguous and plausible: the double-support end configuration
//! (1–4), the single-support middle configuration (5–10), the double-support end velocity
//! (11–15), the single-support end velocity (21–26), the rear-toe reaction `d0, d1, d2`
//! (27–29) and `T_DS = 0.1306 s` (30). The five entries 16–20 should hold the heel-strike
//! configuration `x_h, y_h, q_trunk, d` plus SPEC's extra `q_foot2(T)`, but their values
//! `(0.8486, 0.1964, 0.8611, -0.1824, 0.0782)` fit no assignment: literally, `d` comes out
//! negative; under every one of the 120 permutations, with `y_h` measured from the ankle or
//! from the ground, one of the two legs is out of reach on SPEC's model (see
//! `tests/gait.rs`). The most plausible partial reading is `q_trunk = -0.1824` (the trunk's
//! other values are `-0.1649` and `-0.2859`) and `q_foot2(T) = 0.0782` (toe up at the heel
//! strike); no pair of the remaining `(0.8486, 0.1964, 0.8611)` is a hip within reach
//! together with a step the swing leg can span.
//!
//! [`paper_gait2_params`] therefore reads the vector in Eq. (38) order, takes `q_trunk(T)`
//! from entry 19, replaces the unreadable hip and landing-foot angle `(x_h, y_h,
//! q_foot2(T))` by the built-in starting point's at the gait's speed
//! ([`initial_guess`](super::initial::initial_guess)), and takes the longest step length,
//! at most the start's, that assembles: the paper's double-support end configuration
//! (front shin 0.1339 rad, thigh 0.2044 rad) leaves the rear leg only ~0.3 m of step on
//! SPEC's crossed knee. [`paper_gait2_literal`] gives the literal reading, which does not
//! assemble.
//!
//! [`paper_params`] is the one reading every front end uses (`fbknee evaluate --paper`,
//! `fbknee.Gait.paper_params()`), and [`paper_label`] says in words which vector it is.

use super::initial::initial_guess;
use super::{Gait, GaitKind};
use crate::error::{Error, Result};

/// The paper's gait-1 vector at 2.2 km/h (its Eq. (44)), in Eq. (37) order (ours).
pub const PAPER_GAIT1: [f64; 16] = [
    0.1221, 0.7938, 0.2485, -0.0338, 0.0124, 0.0165, -0.0194, -0.0419, -0.0894, -0.0063, 0.7358,
    -2.6541, 0.2075, -1.6897, 3.3207, 0.8978,
];

/// The paper's gait-2 vector at 2.2 km/h (its §6), as published (30 values).
pub const PAPER_GAIT2: [f64; 30] = [
    0.1339, 0.2044, -0.1649, -0.0262, -0.1649, -0.1834, -0.0071, 0.0210, 0.1863, -0.2859, -0.1242,
    -2.0181, -2.2213, -0.4860, -1.2059, 0.8486, 0.1964, 0.8611, -0.1824, 0.0782, -3.2424, -1.3756,
    -0.6881, 0.6367, -2.0984, 0.3225, 54.6085, -249.6218, 410.1424, 0.1306,
];

/// Speed (km/h) of both published vectors.
pub const PAPER_SPEED_KMH: f64 = 2.2;

/// For each of our gait-2 parameters, the 1-based index of the paper's entry that the
/// literal Eq. (38) reading puts there (entries 16–20 as `x_h, y_h, q_trunk, d`, then
/// SPEC's `q_foot2(T)`).
pub const GAIT2_FROM_EQ38: [usize; 30] = [
    4, 1, 2, 3, // q_foot2, q_shin1, q_thigh1, q_trunk at T_DS
    11, 12, 13, 14, 15, // velocities at T_DS
    30, // T_DS
    27, 28, 29, // d0, d1, d2
    5, 6, 7, 8, 9, 10, // single-support middle configuration
    16, 17, 18, 19, 20, // x_h, y_h, q_trunk, d, q_foot2 at T
    21, 22, 23, 24, 25, 26, // single-support end velocity
];

/// The literal Eq. (38) reading of a 30-entry paper-order vector, in our gait-2 order.
/// For [`PAPER_GAIT2`] its step length is negative (`d = -0.1824`): it does not assemble.
pub fn paper_gait2_literal(paper: &[f64; 30]) -> [f64; 30] {
    GAIT2_FROM_EQ38.map(|i| paper[i - 1])
}

/// The paper's gait-2 vector made evaluable on `gait` (module docs): the literal Eq. (38)
/// reading with `q_trunk(T)` from entry 19, `x_h(T)`, `y_h(T)`, `q_foot2(T)` from the
/// built-in starting point at the gait's speed, and the longest step `d` on a
/// [`STEP_GRID`] grid, at most the start's, for which the step assembles (the last
/// assembly error if none does).
pub fn paper_gait2_params(gait: &Gait, paper: &[f64; 30]) -> Result<Vec<f64>> {
    if gait.kind() != GaitKind::Two {
        return Err(Error::invalid(
            "gait",
            f64::from(gait.kind().number()),
            "the paper's gait-2 vector needs gait 2",
        ));
    }
    let mut p = paper_gait2_literal(paper).to_vec();
    let start = initial_guess(gait)?;
    p[19] = start[19]; // x_h(T)
    p[20] = start[20]; // y_h(T)
    p[21] = paper[18]; // q_trunk(T)
    p[23] = start[23]; // q_foot2(T)
                       // The longest step (1 mm grid, at most the start's) that the paper's double-support end
                       // configuration lets the rear leg reach.
    let mut last = None;
    for k in 0..=(start[22] / STEP_GRID).floor() as usize {
        p[22] = start[22] - k as f64 * STEP_GRID;
        match gait.evaluate(&p, false) {
            Ok(_) => return Ok(p),
            Err(e) => last = Some(e),
        }
    }
    Err(last.unwrap_or_else(|| Error::invalid("d", start[22], "no step length assembles")))
}

/// The paper's vector for `gait`, made evaluable: [`PAPER_GAIT1`] as published for gait 1,
/// [`paper_gait2_params`] of [`PAPER_GAIT2`] for gait 2.
pub fn paper_params(gait: &Gait) -> Result<Vec<f64>> {
    match gait.kind() {
        GaitKind::One => Ok(PAPER_GAIT1.to_vec()),
        GaitKind::Two => paper_gait2_params(gait, &PAPER_GAIT2),
    }
}

/// What [`paper_params`] gives for `kind`, in words (for a report's `parameters` line).
pub fn paper_label(kind: GaitKind) -> &'static str {
    match kind {
        GaitKind::One => "the paper's gait-1 vector (Eq. (44))",
        GaitKind::Two => "the paper's gait-2 vector (x_h, y_h, d, q_foot2(T) repaired)",
    }
}

/// Grid (m) on which [`paper_gait2_params`] shortens the step until it assembles.
pub const STEP_GRID: f64 = 1e-3;

#[cfg(test)]
mod tests {
    use super::*;
    use crate::gait::gait2::PARAM_NAMES;

    #[test]
    fn eq38_reading_is_a_permutation() {
        let mut seen = GAIT2_FROM_EQ38.to_vec();
        seen.sort_unstable();
        assert_eq!(seen, (1..=30).collect::<Vec<_>>());
        let p = paper_gait2_literal(&PAPER_GAIT2);
        assert_eq!(p[9], 0.1306, "{}", PARAM_NAMES[9]);
        assert_eq!(p[12], 410.1424, "{}", PARAM_NAMES[12]);
        assert_eq!(p[22], -0.1824, "{}", PARAM_NAMES[22]);
    }
}
