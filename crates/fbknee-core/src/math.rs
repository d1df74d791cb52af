//! Small planar-geometry helpers shared by every module: the body axes `u(q)`, `v(q)` of
//! SPEC §1 and 2-D cross products.

use nalgebra::Vector2;

/// 2-D vector alias used throughout the crate.
pub type Vec2 = Vector2<f64>;

/// The body's "forward" axis `u(q) = (cos q, sin q)`.
#[inline]
pub fn u(q: f64) -> Vec2 {
    Vec2::new(q.cos(), q.sin())
}

/// The body's "up" axis `v(q) = (-sin q, cos q)`; `v' = -u` and `u' = v`.
#[inline]
pub fn v(q: f64) -> Vec2 {
    Vec2::new(-q.sin(), q.cos())
}

/// The scalar cross product `a.x b.y - a.y b.x`.
#[inline]
pub fn cross(a: &Vec2, b: &Vec2) -> f64 {
    a.x * b.y - a.y * b.x
}

/// `a` rotated by +90° (counter-clockwise).
#[inline]
pub fn perp(a: &Vec2) -> Vec2 {
    Vec2::new(-a.y, a.x)
}

/// Angle `phi` such that `v(phi)` points along `w` (`w` need not be unit).
#[inline]
pub fn angle_of_v(w: &Vec2) -> f64 {
    (-w.x).atan2(w.y)
}

/// Wraps an angle into `(-pi, pi]`.
#[inline]
pub fn wrap_angle(a: f64) -> f64 {
    let t = std::f64::consts::TAU;
    let mut r = a.rem_euclid(t);
    if r > std::f64::consts::PI {
        r -= t;
    }
    r
}
