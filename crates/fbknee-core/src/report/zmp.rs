//! The zero-moment point (centre of pressure) of a recorded sample on the ground, in both
//! phases: in single support the flat stance foot's (`Sample::zmp_x`, relative to its
//! ankle), in double support the point between the front heel and the rear toe where
//! their vertical forces balance.

use crate::dynamics::Biped;
use crate::gait::Sample;

/// Least total vertical force (N) for which a double-support ZMP is defined.
pub const MIN_VERTICAL_FORCE: f64 = 1e-9;

/// The double-support ZMP (world x, m) of vertical forces `fy_heel` at the front heel
/// (`heel_x`) and `fy_toe` at the rear toe (`toe_x`): their force-weighted mean, `None`
/// when the total vertical force is not above [`MIN_VERTICAL_FORCE`].
pub fn double_support_zmp(heel_x: f64, fy_heel: f64, toe_x: f64, fy_toe: f64) -> Option<f64> {
    let fy = fy_heel + fy_toe;
    (fy > MIN_VERTICAL_FORCE).then(|| (fy_heel * heel_x + fy_toe * toe_x) / fy)
}

/// The ZMP of a recorded sample on the ground (world x, m, in the record's frame), in
/// either phase: single support, the stance ankle's x plus `zmp_x`; double support,
/// [`double_support_zmp`] of the front heel (leg 1) and rear toe (leg 2). `None` when the
/// sample has none (no vertical force, or a reaction of another shape).
pub fn ground_zmp(biped: &Biped, s: &Sample) -> Option<f64> {
    if s.x.len() != biped.n() {
        return None;
    }
    let points = biped.points(&s.x);
    let x_of = |name: &str| points.iter().find(|(n, _)| n == name).map(|(_, p)| p.x);
    match (s.phase, s.reaction.as_slice()) {
        ("ss", [_, _, _]) => Some(x_of("ankle1")? + s.zmp_x?),
        ("ds", &[_, fy_heel, _, fy_toe]) => {
            double_support_zmp(x_of("heel1")?, fy_heel, x_of("toe2")?, fy_toe)
        }
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_double_support_zmp_balances_the_vertical_forces() {
        assert_eq!(double_support_zmp(0.0, 100.0, 1.0, 300.0), Some(0.75));
        assert_eq!(double_support_zmp(0.0, 0.0, 1.0, 0.0), None);
        assert_eq!(double_support_zmp(0.0, -5.0, 1.0, 2.0), None);
    }
}
