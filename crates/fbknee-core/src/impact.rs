//! Inelastic impacts (paper Eqs. (27)–(32), SPEC §8): the configuration is unchanged, the
//! velocities jump, impulses act at the contacts that are constrained after the impact and
//! in the knee loops:
//!
//! ```text
//! A (ẋ⁺ - ẋ⁻) = J_loop^T i_loop + sum_c J_c^T i_c,   J_loop ẋ⁺ = 0,   J_c ẋ⁺ = 0.
//! ```
//!
//! A foot that takes off carries no impulse and is not constrained; validity asks that
//! every impulse lie in its friction cone with a non-negative normal part, that a flat
//! impulse's centre of pressure lie under the foot, and that the taking-off foot's heel and
//! toe leave upwards.

use nalgebra::{DMatrix, DVector};
use serde::Serialize;

use crate::dynamics::{Biped, BipedData, Contact};
use crate::error::{Error, Result};
use crate::scalar::{LinearSystem, Real};

/// The impulse at one contact.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ContactImpulse<T: Real = f64> {
    /// `flat`, `heel` or `toe`.
    pub kind: &'static str,
    /// Leg index (0 for leg 1).
    pub leg: usize,
    /// `(ix, iy)` world impulse, plus the couple about the sole point for a flat contact.
    pub impulse: Vec<T>,
    /// For a flat contact: centre of pressure relative to the ankle, `couple / iy`.
    pub cop_x: Option<T>,
}

/// The checks of an impact's physical validity (each `true` when it holds).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ImpactValidity {
    /// Every normal impulse `iy >= 0`.
    pub normal_impulse_positive: bool,
    /// Every `|ix| <= f iy`.
    pub friction_cone: bool,
    /// Every flat impulse's CoP lies between heel and toe.
    pub cop_inside_foot: bool,
    /// The points of the contacts that end (`leaving`) move upwards after the impact.
    pub leaving_upwards: bool,
}

impl ImpactValidity {
    /// All checks hold.
    pub fn all(&self) -> bool {
        self.normal_impulse_positive
            && self.friction_cone
            && self.cop_inside_foot
            && self.leaving_upwards
    }
}

/// The outcome of an impact.
///
/// Generic over the kernel's scalar; the validity checks are on the real parts.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Impact<T: Real = f64> {
    /// Velocities just after.
    pub xd_plus: Vec<T>,
    /// Loop impulses (x, y per knee).
    pub loop_impulses: Vec<T>,
    /// The impulse at each contact constrained after the impact, in the order given.
    pub contacts: Vec<ContactImpulse<T>>,
    /// Kinetic energy before and after.
    pub kinetic: [T; 2],
    /// Vertical velocities of the heel and toe of each leg after the impact
    /// `[[heel1, toe1], [heel2, toe2]]`.
    pub foot_vy_plus: [[T; 2]; 2],
    /// Validity checks (with the model's friction coefficient).
    pub validity: ImpactValidity,
}

fn contact_kind(c: Contact) -> &'static str {
    match c {
        Contact::Flat(_) => "flat",
        Contact::Heel(_) => "heel",
        Contact::Toe(_) => "toe",
    }
}

impl Biped {
    /// The contact impulses of an impact per unit pre-impact velocity of the rows of
    /// `after[contact]`: column `k` holds every contact impulse of `after` (stacked in
    /// order, as in [`Impact::contacts`]) for a pre-impact velocity whose constraint rows
    /// (loops and `after`) are all zero but row `k` of that contact, which is one. The
    /// impact is linear in those rows (the system of [`Biped::impact`] with
    /// `ẋ⁺ = ẋ⁻ + δ`: `A δ = J^T i`, `J δ = -J ẋ⁻`), so the impulses of a pre-impact
    /// velocity that keeps the loops and the other contacts closed are this matrix times
    /// that contact's velocity (gait 2's heel strike: docs/MODEL.md).
    pub fn impulse_response(
        &self,
        x: &[f64],
        after: &[Contact],
        contact: usize,
        data: &mut BipedData,
    ) -> Result<DMatrix<f64>> {
        let n = self.n();
        if contact >= after.len() {
            return Err(Error::DimensionMismatch {
                what: "impulse_response: contact index".into(),
                expected: after.len(),
                got: contact,
            });
        }
        let (k, jd) = self.kkt_matrix(x, &vec![0.0; n], after, data)?;
        let m = jd.len();
        let nl = self.n_loop();
        let lu = k.lu();
        let first = nl + after[..contact].iter().map(|c| c.rows()).sum::<usize>();
        let rows = after[contact].rows();
        let mut out = DMatrix::zeros(m - nl, rows);
        for r in 0..rows {
            let mut rhs = DVector::zeros(n + m);
            rhs[n + first + r] = -1.0;
            let sol = lu.solve(&rhs).ok_or_else(|| Error::Singular {
                what: "impact KKT matrix".into(),
            })?;
            if sol.iter().any(|v| !v.is_finite()) {
                return Err(Error::Singular {
                    what: "impact KKT matrix".into(),
                });
            }
            out.column_mut(r).copy_from(&sol.rows(n + nl, m - nl));
        }
        Ok(out)
    }
}

impl<T: Real> Biped<T> {
    /// The impact at configuration `x` with velocities `xd_minus`, the contacts in `after`
    /// constrained (and impulsive) afterwards. `leaving` names the contacts that were active
    /// before and end here (the taking-off foot): their points (heel and toe of a flat
    /// contact, the pivot otherwise) must move upwards after the impact. A contact both in
    /// `after` and in `leaving`, or twice in `leaving`, is an `InvalidParameter`.
    pub fn impact(
        &self,
        x: &[T],
        xd_minus: &[T],
        after: &[Contact],
        leaving: &[Contact],
        data: &mut BipedData<T>,
    ) -> Result<Impact<T>> {
        for (i, c) in leaving.iter().enumerate() {
            let clash = if after.contains(c) {
                Some("both stays (`after`) and leaves")
            } else if leaving[..i].contains(c) {
                Some("is listed twice in `leaving`")
            } else {
                None
            };
            if let Some(why) = clash {
                return Err(Error::invalid(
                    "leaving",
                    f64::NAN,
                    format!("contact {}{} {why}", contact_kind(*c), c.leg() + 1),
                ));
            }
        }
        let (k, jd) = self.kkt_matrix(x, xd_minus, after, data)?;
        let m = jd.len();
        let n = self.n();
        let mut sol = DVector::zeros(n + m);
        let p = &data.mass_matrix * DVector::from_column_slice(xd_minus);
        sol.rows_mut(0, n).copy_from(&p);
        if !LinearSystem::new(n + m, |r, c| k[(r, c)]).solve(sol.as_mut_slice()) {
            return Err(Error::Singular {
                what: "impact KKT matrix".into(),
            });
        }
        let xd_plus: Vec<T> = sol.rows(0, n).iter().copied().collect();
        let nl = self.n_loop();
        let loop_impulses = sol.rows(n, nl).iter().copied().collect();
        let mut contacts = Vec::new();
        let mut row = n + nl;
        let f = &self.model().foot;
        let mu = self.model().run.friction;
        let mut validity = ImpactValidity {
            normal_impulse_positive: true,
            friction_cone: true,
            cop_inside_foot: true,
            leaving_upwards: true,
        };
        for &c in after {
            let imp: Vec<T> = sol.rows(row, c.rows()).iter().copied().collect();
            row += c.rows();
            let (kind, cop) = match c {
                Contact::Flat(_) => ("flat", Some(imp[2] / imp[1])),
                Contact::Heel(_) => ("heel", None),
                Contact::Toe(_) => ("toe", None),
            };
            let (ix, iy) = (imp[0].re(), imp[1].re());
            validity.normal_impulse_positive &= iy >= 0.0;
            validity.friction_cone &= ix.abs() <= mu * iy;
            if let Some(cx) = cop.map(|v| v.re()) {
                validity.cop_inside_foot &=
                    cx >= -f.heel_to_ankle && cx <= f.length - f.heel_to_ankle;
            }
            contacts.push(ContactImpulse {
                kind,
                leg: c.leg(),
                impulse: imp,
                cop_x: cop,
            });
        }
        let mut foot_vy_plus = [[T::zero(); 2]; 2];
        let t = crate::dynamics::chain::Trig::new(x);
        for (leg, v) in foot_vy_plus.iter_mut().enumerate() {
            let lp = self.leg_points(leg);
            *v = [
                lp.heel.velocity(&t, &xd_plus).y,
                lp.toe.velocity(&t, &xd_plus).y,
            ];
        }
        for &c in leaving {
            let vy = foot_vy_plus[c.leg()];
            let vy = [vy[0].re(), vy[1].re()];
            validity.leaving_upwards &= match c {
                Contact::Flat(_) => vy[0] >= 0.0 && vy[1] >= 0.0,
                Contact::Heel(_) => vy[0] >= 0.0,
                Contact::Toe(_) => vy[1] >= 0.0,
            };
        }
        Ok(Impact {
            kinetic: [
                self.kinetic_energy(x, xd_minus),
                self.kinetic_energy(x, &xd_plus),
            ],
            xd_plus,
            loop_impulses,
            contacts,
            foot_vy_plus,
            validity,
        })
    }
}
