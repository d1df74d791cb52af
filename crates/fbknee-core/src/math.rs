//! Small planar-geometry helpers shared by every module: the body axes `u(q)`, `v(q)` of
//! SPEC §1 and 2-D cross products, generic over the kernel's scalar ([`Real`]).

use nalgebra::Vector2;

use crate::scalar::Real;

/// 2-D vector alias used throughout the crate.
pub type Vec2 = Vector2<f64>;

/// 2-D vector of the kernel's scalar.
pub type V2<T> = Vector2<T>;

/// The body's "forward" axis `u(q) = (cos q, sin q)`.
#[inline]
pub fn u<T: Real>(q: T) -> V2<T> {
    V2::new(q.cos(), q.sin())
}

/// The body's "up" axis `v(q) = (-sin q, cos q)`; `v' = -u` and `u' = v`.
#[inline]
pub fn v<T: Real>(q: T) -> V2<T> {
    V2::new(-q.sin(), q.cos())
}

/// The scalar cross product `a.x b.y - a.y b.x`.
#[inline]
pub fn cross<T: Real>(a: &V2<T>, b: &V2<T>) -> T {
    a.x * b.y - a.y * b.x
}

/// `a` rotated by +90° (counter-clockwise).
#[inline]
pub fn perp<T: Real>(a: &V2<T>) -> V2<T> {
    V2::new(-a.y, a.x)
}

/// Angle `phi` such that `v(phi)` points along `w` (`w` need not be unit).
#[inline]
pub fn angle_of_v<T: Real>(w: &V2<T>) -> T {
    (-w.x).atan2(w.y)
}

/// `w` rotated by `q`: `R(q) w = (cos q w.x - sin q w.y, sin q w.x + cos q w.y)` (the
/// rounding of [`crate::dynamics::chain::rot`], for a vector of the kernel's scalar).
#[inline]
pub fn rotate<T: Real>(q: T, w: &V2<T>) -> V2<T> {
    let (c, s) = (q.cos(), q.sin());
    V2::new(c * w.x - s * w.y, s * w.x + c * w.y)
}

/// A constant vector of the kernel's scalar.
#[inline]
pub fn lift2<T: Real>(a: &Vec2) -> V2<T> {
    V2::new(T::cst(a.x), T::cst(a.y))
}

/// The real part of a vector.
#[inline]
pub fn re2<T: Real>(a: &V2<T>) -> Vec2 {
    Vec2::new(a.x.re(), a.y.re())
}

/// Wraps an angle into `(-pi, pi]` (the shift is chosen on the real part; tangents pass).
#[inline]
pub fn wrap_angle<T: Real>(a: T) -> T {
    let t = std::f64::consts::TAU;
    let r0 = a.re();
    let mut r = r0.rem_euclid(t);
    if r > std::f64::consts::PI {
        r -= t;
    }
    // `a + (r - r0)` would round differently from `r` for f64: keep `r` as the value.
    T::with_tangents_of(r, &a, 1.0)
}
