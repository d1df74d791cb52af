//! `fbknee.Biped`, mirroring `fbknee_core::dynamics` and `fbknee_core::impact`: the
//! closed-loop planar biped (SPEC §4–§8) — mass matrix, bias, actuation, loop and contact
//! Jacobians, named points, energies and momenta, state completion per phase, inverse and
//! forward dynamics, and inelastic impacts.
//!
//! The class holds the core's immutable `Biped` (constants only) and allocates a fresh
//! `BipedData` per call, so one `Biped` is safely shared between threads; the heavy calls
//! convert their inputs to owned `Vec`s first and run with the GIL released
//! ([`detach`]).
//!
//! Contacts are named `"flat1"`, `"heel2"`, `"toe1"`, ... (kind, then leg 1 or 2; SPEC §6).

use std::path::PathBuf;

use fbknee_core::dynamics::{Biped, BipedData, Contact, TORQUE_NAMES};
use fbknee_core::error::Num;
use fbknee_core::impact::Impact;
use fbknee_core::kinematics::leg::FlexionBranch;
use fbknee_core::math::Vec2;
use fbknee_core::{Error, KneeKind, Model};
use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray1, PyArray2};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

use crate::errors::to_pyerr;
use crate::model::PyModel;
use crate::util::{array1_f64, check_result, detach, vec2};

/// The contact names accepted everywhere, for error messages.
const CONTACT_NAMES: &str = "flat1, flat2, heel1, heel2, toe1, toe2";

/// The rear-leg knee branches of double-support completion, for error messages.
const BRANCH_NAMES: &str = "flexed, extended, smallest_non_negative";

/// Parses a contact name (`"flat1"`, `"heel2"`, `"toe1"`, ...; case and surrounding
/// whitespace ignored).
fn parse_contact(s: &str) -> fbknee_core::Result<Contact> {
    let t = s.trim().to_ascii_lowercase();
    let unknown = || Error::UnknownOption {
        what: "contact".into(),
        value: s.into(),
        expected: CONTACT_NAMES.into(),
    };
    let (kind, leg) = if let Some(kind) = t.strip_suffix('1') {
        (kind, 0)
    } else if let Some(kind) = t.strip_suffix('2') {
        (kind, 1)
    } else {
        return Err(unknown());
    };
    match kind {
        "flat" => Ok(Contact::Flat(leg)),
        "heel" => Ok(Contact::Heel(leg)),
        "toe" => Ok(Contact::Toe(leg)),
        _ => Err(unknown()),
    }
}

/// The Python name of a contact (the inverse of [`parse_contact`]).
fn contact_name(c: Contact) -> String {
    let kind = match c {
        Contact::Flat(_) => "flat",
        Contact::Heel(_) => "heel",
        Contact::Toe(_) => "toe",
    };
    format!("{kind}{}", c.leg() + 1)
}

/// Parses a list of contact names. With `distinct_legs`, two contacts on the same foot
/// (redundant constraints, e.g. `flat1` with `heel1`) are refused as a SingularError
/// naming them, rather than left to a numerically singular solve.
fn parse_contacts(
    what: &str,
    names: &[String],
    distinct_legs: bool,
) -> fbknee_core::Result<Vec<Contact>> {
    let contacts = names
        .iter()
        .map(|s| parse_contact(s))
        .collect::<fbknee_core::Result<Vec<_>>>()?;
    if distinct_legs {
        for (i, a) in contacts.iter().enumerate() {
            if let Some(b) = contacts[..i].iter().find(|b| b.leg() == a.leg()) {
                return Err(Error::Singular {
                    what: format!(
                        "{what}: {} and {} constrain the same foot (redundant constraints)",
                        contact_name(*b),
                        contact_name(*a)
                    ),
                });
            }
        }
    }
    Ok(contacts)
}

fn parse_branch(s: &str) -> fbknee_core::Result<FlexionBranch> {
    match s.trim().to_ascii_lowercase().as_str() {
        "flexed" => Ok(FlexionBranch::Flexed),
        "extended" => Ok(FlexionBranch::Extended),
        "smallest_non_negative" => Ok(FlexionBranch::SmallestNonNegative),
        _ => Err(Error::UnknownOption {
            what: "rear_branch".into(),
            value: s.into(),
            expected: BRANCH_NAMES.into(),
        }),
    }
}

/// A new C-contiguous `float64` array of shape `(rows, cols)` with entries `f(r, c)`.
fn matrix<'py>(
    py: Python<'py>,
    rows: usize,
    cols: usize,
    f: impl Fn(usize, usize) -> f64,
) -> Bound<'py, PyArray2<f64>> {
    Array2::from_shape_fn((rows, cols), |(r, c)| f(r, c)).into_pyarray(py)
}

/// A new 1-D `float64` array holding `v`.
fn array<'py>(py: Python<'py>, v: impl IntoIterator<Item = f64>) -> Bound<'py, PyArray1<f64>> {
    PyArray1::from_vec(py, v.into_iter().collect())
}

/// A solve's result must be finite: a non-finite entry means the system was numerically
/// singular, reported as `Error::Singular` of `what`.
fn check_solution(what: &str, xs: &[f64]) -> fbknee_core::Result<()> {
    if xs.iter().all(|v| v.is_finite()) {
        Ok(())
    } else {
        Err(Error::Singular { what: what.into() })
    }
}

/// The closed-loop planar biped of a model (SPEC §4–§8): a four-bar biped has 13
/// coordinates and 4 loop-closure rows, a revolute one 9 and none.
///
/// Coordinates (SPEC order, see `coordinates`): `[q_foot1, q_foot2, q_shin1, q_thigh1,
/// q_thigh2, q_shin2, q_trunk, q_bc1, q_ad1, q_bc2, q_ad2, x_hip, y_hip]` (revolute: no
/// bar angles). Angles are absolute from the upward vertical, counter-clockwise positive;
/// `x_hip, y_hip` are world positions. Torques are `[ankle1, ankle2, knee1, hip1, hip2,
/// knee2]` (SPEC §5). Contacts are named `"flat1"`, `"flat2"`, `"heel1"`, `"heel2"`,
/// `"toe1"`, `"toe2"` (SPEC §6).
///
/// State arguments must be 1-D float64 numpy arrays of the right length (else
/// DimensionError) and finite (else NotFiniteError). Immutable and thread-safe; the heavy
/// calls (completion, inverse and forward dynamics, impacts) release the GIL.
#[pyclass(name = "Biped", module = "fbknee", frozen)]
pub struct PyBiped {
    inner: Biped,
}

impl PyBiped {
    fn new(model: &Model) -> fbknee_core::Result<Self> {
        Ok(PyBiped {
            inner: Biped::new(model)?,
        })
    }

    /// A state-sized array: 1-D float64, length `n`, finite.
    fn state(&self, x: &Bound<'_, PyAny>, what: &str) -> PyResult<Vec<f64>> {
        let v = array1_f64(x, what)?;
        self.inner.check_state(what, &v).map_err(to_pyerr)?;
        Ok(v)
    }

    /// Fresh buffers filled at `(x, xd)`.
    fn computed(&self, x: &[f64], xd: &[f64]) -> BipedData {
        let mut data = self.inner.data();
        self.inner.compute_unchecked(x, xd, &mut data);
        data
    }

    fn zeros(&self) -> Vec<f64> {
        vec![0.0; self.inner.n()]
    }
}

/// A 1-D array of exactly `len` finite entries.
fn fixed(x: &Bound<'_, PyAny>, what: &str, len: usize) -> PyResult<Vec<f64>> {
    let v = array1_f64(x, what)?;
    fbknee_core::error::check_len(what, &v, len).map_err(to_pyerr)?;
    fbknee_core::error::check_finite(what, &v).map_err(to_pyerr)?;
    Ok(v)
}

fn impact_dict<'py>(py: Python<'py>, imp: Impact) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("xd_plus", PyArray1::from_vec(py, imp.xd_plus))?;
    d.set_item("loop_impulses", PyArray1::from_vec(py, imp.loop_impulses))?;
    let contacts = PyList::empty(py);
    for c in imp.contacts {
        let cd = PyDict::new(py);
        cd.set_item("kind", c.kind)?;
        cd.set_item("leg", c.leg + 1)?;
        cd.set_item("impulse", PyArray1::from_vec(py, c.impulse))?;
        cd.set_item("cop_x", c.cop_x)?;
        contacts.append(cd)?;
    }
    d.set_item("contacts", contacts)?;
    d.set_item("kinetic", (imp.kinetic[0], imp.kinetic[1]))?;
    let vy = imp.foot_vy_plus;
    d.set_item("foot_vy_plus", matrix(py, 2, 2, |r, c| vy[r][c]))?;
    let v = PyDict::new(py);
    v.set_item(
        "normal_impulse_positive",
        imp.validity.normal_impulse_positive,
    )?;
    v.set_item("friction_cone", imp.validity.friction_cone)?;
    v.set_item("cop_inside_foot", imp.validity.cop_inside_foot)?;
    v.set_item("leaving_upwards", imp.validity.leaving_upwards)?;
    d.set_item("validity", v)?;
    Ok(d)
}

#[pymethods]
impl PyBiped {
    /// Pickle (and `copy`) support: rebuilt from its model.
    fn __reduce__<'py>(&self, py: Python<'py>) -> PyResult<(Bound<'py, PyAny>, (PyModel,))> {
        let from_model = py.get_type::<PyBiped>().getattr("from_model")?;
        Ok((from_model, (self.model(),)))
    }

    /// The biped of the built-in model (paper Table 1, SPEC defaults) with the given knee
    /// kind: `"crossed"` (the paper's design), `"open"` or `"revolute"`.
    ///
    /// Raises UnknownOptionError for any other kind.
    #[staticmethod]
    #[pyo3(signature = (knee = "crossed"))]
    fn default(knee: &str) -> PyResult<Self> {
        let kind: KneeKind = knee.parse().map_err(to_pyerr)?;
        Ok(PyBiped {
            inner: Biped::default_with(kind),
        })
    }

    /// The biped of a model file (str or os.PathLike; TOML or JSON, as `Model.from_file`).
    ///
    /// Raises IoError, ParseError, InvalidParameterError or CannotAssembleError.
    #[staticmethod]
    fn from_file(py: Python<'_>, path: PathBuf) -> PyResult<Self> {
        detach(py, move || PyBiped::new(&Model::from_file(&path)?))
    }

    /// The biped of a `Model`.
    #[staticmethod]
    fn from_model(py: Python<'_>, model: &PyModel) -> PyResult<Self> {
        let model = model.inner.clone();
        detach(py, move || PyBiped::new(&model))
    }

    /// The model this biped was built from (a new `Model`).
    #[getter]
    fn model(&self) -> PyModel {
        self.inner.model().clone().into()
    }

    /// Number of generalised coordinates: 13 (four-bar knees) or 9 (revolute).
    #[getter]
    fn n(&self) -> usize {
        self.inner.n()
    }

    /// Number of loop-closure rows: 4 (two four-bar knees, x and y each) or 0.
    #[getter]
    fn n_loop(&self) -> usize {
        self.inner.n_loop()
    }

    /// The coordinate names in SPEC order (a new list of str, length `n`).
    #[getter]
    fn coordinates(&self) -> Vec<&'static str> {
        self.inner.coordinate_names().to_vec()
    }

    /// The six torque names in SPEC §5 order: ankle1, ankle2, knee1, hip1, hip2, knee2.
    #[getter]
    fn torque_names(&self) -> Vec<&'static str> {
        TORQUE_NAMES.to_vec()
    }

    /// Total mass (kg): bodies, bars, and any revolute knee point masses.
    #[getter]
    fn total_mass(&self) -> f64 {
        self.inner.total_mass()
    }

    /// The knee's kind: `"crossed"`, `"open"` or `"revolute"`.
    #[getter]
    fn knee_kind(&self) -> &'static str {
        self.inner.knee().kind().name()
    }

    /// The mass matrix `A(x)`: a new (n, n) float64 array, symmetric positive definite.
    fn mass_matrix<'py>(
        &self,
        py: Python<'py>,
        x: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let x = self.state(x, "x")?;
        let d = self.computed(&x, &self.zeros());
        let (n, a) = (self.inner.n(), &d.mass_matrix);
        check_result("the mass matrix", a.as_slice(), &[("x", &x)])?;
        Ok(matrix(py, n, n, |r, c| a[(r, c)]))
    }

    /// The bias `h(x, xd)` (Coriolis, centrifugal and gravity terms) of
    /// `A xdd + h = D_Gamma Gamma + J_loop^T f_loop + sum J_c^T r`: a new (n,) array.
    fn bias_forces<'py>(
        &self,
        py: Python<'py>,
        x: &Bound<'py, PyAny>,
        xd: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let x = self.state(x, "x")?;
        let xd = self.state(xd, "xd")?;
        let d = self.computed(&x, &xd);
        check_result(
            "the bias h(x, xd)",
            d.bias.as_slice(),
            &[("x", &x), ("xd", &xd)],
        )?;
        Ok(array(py, d.bias.iter().copied()))
    }

    /// The gravity part of the bias (`h` at zero velocity): a new (n,) array.
    fn gravity_forces<'py>(
        &self,
        py: Python<'py>,
        x: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let x = self.state(x, "x")?;
        let d = self.computed(&x, &self.zeros());
        check_result("the gravity forces", d.gravity.as_slice(), &[("x", &x)])?;
        Ok(array(py, d.gravity.iter().copied()))
    }

    /// `D_Gamma` (SPEC §5): a new (n, 6) array whose column i holds the gradient of joint
    /// variable i (ankle `q_foot - q_shin`, knee the motor's angle, hip
    /// `q_thigh - q_trunk`). Constant: the joint variables are linear in `x`.
    fn actuation_matrix<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        let mut d = self.inner.data();
        self.inner.actuation_into(&mut d.actuation);
        let a = &d.actuation;
        matrix(py, self.inner.n(), 6, |r, c| a[(r, c)])
    }

    /// The loop-closure Jacobian `J_loop(x)`: a new (n_loop, n) array (rows: x and y of
    /// `A + d v(q_ad) - X_d`, knee 1 then knee 2; (0, n) for revolute knees).
    fn loop_jacobian<'py>(
        &self,
        py: Python<'py>,
        x: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let x = self.state(x, "x")?;
        let d = self.computed(&x, &self.zeros());
        let j = &d.loop_jacobian;
        Ok(matrix(py, self.inner.n_loop(), self.inner.n(), |r, c| {
            j[(r, c)]
        }))
    }

    /// `J_loop'(x, xd) xd`, the velocity-product term of the loops' acceleration
    /// constraint `J_loop xdd + J_loop' xd = 0`: a new (n_loop,) array.
    fn loop_jdot_xd<'py>(
        &self,
        py: Python<'py>,
        x: &Bound<'py, PyAny>,
        xd: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let x = self.state(x, "x")?;
        let xd = self.state(xd, "xd")?;
        let d = self.computed(&x, &xd);
        Ok(array(py, d.loop_bias.iter().copied()))
    }

    /// The loop-closure residuals `A + d v(q_ad) - X_d` per knee (x, y): a new (n_loop,)
    /// array, zero on an assembled configuration.
    fn loop_residual<'py>(
        &self,
        py: Python<'py>,
        x: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let x = self.state(x, "x")?;
        Ok(PyArray1::from_vec(py, self.inner.loop_residual(&x)))
    }

    /// A contact's Jacobian and velocity-product term: `(J, Jdot_xd)`, J of shape (rows, n)
    /// and Jdot_xd of shape (rows,), rows 3 for a flat foot (x, y of the sole point below
    /// the ankle, then the foot angle) and 2 for a heel or toe pivot (x, y).
    ///
    /// `contact` is `"flat1"`, `"heel2"`, `"toe1"`, ... (UnknownOptionError otherwise).
    #[allow(clippy::type_complexity)]
    fn contact_jacobian<'py>(
        &self,
        py: Python<'py>,
        x: &Bound<'py, PyAny>,
        xd: &Bound<'py, PyAny>,
        contact: &str,
    ) -> PyResult<(Bound<'py, PyArray2<f64>>, Bound<'py, PyArray1<f64>>)> {
        let x = self.state(x, "x")?;
        let xd = self.state(xd, "xd")?;
        let c = parse_contact(contact).map_err(to_pyerr)?;
        let (j, jd) = self.inner.contact_jacobian(c, &x, &xd);
        let jm = matrix(py, c.rows(), self.inner.n(), |r, k| j[(r, k)]);
        Ok((jm, array(py, jd.iter().copied())))
    }

    /// A contact's constrained values at `x`: the world position `[x, y]` of its point
    /// (the sole point below the ankle for a flat foot, else the heel or toe), followed by
    /// the foot angle for a flat contact. A new array of length 3 (flat) or 2.
    fn contact_position<'py>(
        &self,
        py: Python<'py>,
        x: &Bound<'py, PyAny>,
        contact: &str,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let x = self.state(x, "x")?;
        let c = parse_contact(contact).map_err(to_pyerr)?;
        Ok(PyArray1::from_vec(py, self.inner.contact_position(c, &x)))
    }

    /// Every named point at `x`, in world coordinates: a dict of new (2,) arrays with keys
    /// `hip`, `trunk_top`, `com`, and per leg (suffix 1 or 2) `K_t`, `K_s`, `A`, `B`, `C`,
    /// `D` (all equal to the knee point for a revolute knee), `ankle`, `heel`, `toe`,
    /// `sole`.
    fn points<'py>(&self, py: Python<'py>, x: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyDict>> {
        let x = self.state(x, "x")?;
        let d = PyDict::new(py);
        for (name, p) in self.inner.points(&x) {
            check_result(&format!("point {name}"), &[p.x, p.y], &[("x", &x)])?;
            d.set_item(name, vec2(py, &p))?;
        }
        Ok(d)
    }

    /// The robot's centre of mass at `x`: a new (2,) array.
    fn com<'py>(
        &self,
        py: Python<'py>,
        x: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let x = self.state(x, "x")?;
        let c = self.inner.com(&x);
        check_result("the centre of mass", &[c.x, c.y], &[("x", &x)])?;
        Ok(vec2(py, &c))
    }

    /// The velocity of the robot's centre of mass: a new (2,) array.
    fn com_velocity<'py>(
        &self,
        py: Python<'py>,
        x: &Bound<'py, PyAny>,
        xd: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let x = self.state(x, "x")?;
        let xd = self.state(xd, "xd")?;
        let v = self.inner.com_velocity(&x, &xd);
        check_result("the CoM velocity", &[v.x, v.y], &[("x", &x), ("xd", &xd)])?;
        Ok(vec2(py, &v))
    }

    /// Kinetic energy `1/2 sum (m |v|^2 + I omega^2)` (J).
    fn kinetic_energy(&self, x: &Bound<'_, PyAny>, xd: &Bound<'_, PyAny>) -> PyResult<f64> {
        let x = self.state(x, "x")?;
        let xd = self.state(xd, "xd")?;
        let e = self.inner.kinetic_energy(&x, &xd);
        check_result("the kinetic energy", &[e], &[("x", &x), ("xd", &xd)])?;
        Ok(e)
    }

    /// Potential energy `m g y_com` (J), the ground at y = 0.
    fn potential_energy(&self, x: &Bound<'_, PyAny>) -> PyResult<f64> {
        let x = self.state(x, "x")?;
        let e = self.inner.potential_energy(&x);
        check_result("the potential energy", &[e], &[("x", &x)])?;
        Ok(e)
    }

    /// Linear momentum `m v_com`: a new (2,) array.
    fn linear_momentum<'py>(
        &self,
        py: Python<'py>,
        x: &Bound<'py, PyAny>,
        xd: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let x = self.state(x, "x")?;
        let xd = self.state(xd, "xd")?;
        let p = self.inner.linear_momentum(&x, &xd);
        check_result(
            "the linear momentum",
            &[p.x, p.y],
            &[("x", &x), ("xd", &xd)],
        )?;
        Ok(vec2(py, &p))
    }

    /// Angular momentum (z, counter-clockwise positive) about the fixed world point
    /// `point` (a 1-D float64 array of length 2).
    fn angular_momentum(
        &self,
        x: &Bound<'_, PyAny>,
        xd: &Bound<'_, PyAny>,
        point: &Bound<'_, PyAny>,
    ) -> PyResult<f64> {
        let x = self.state(x, "x")?;
        let xd = self.state(xd, "xd")?;
        let p = fixed(point, "point", 2)?;
        let l = self.inner.angular_momentum(&x, &xd, Vec2::new(p[0], p[1]));
        check_result(
            "the angular momentum",
            &[l],
            &[("x", &x), ("xd", &xd), ("point", &p)],
        )?;
        Ok(l)
    }

    /// The full state `(x, xd, xdd)` (three new (n,) arrays) of single support on the flat
    /// foot of leg 1, its ankle at `(0, H_p)`, from the 6 independent coordinates
    /// `q = [q_foot2, q_shin1, q_thigh1, q_thigh2, q_shin2, q_trunk]` and their rates.
    ///
    /// Raises DimensionError, NotFiniteError, CannotAssembleError (a knee flexion the
    /// four-bar cannot take) or SingularError. Runs with the GIL released.
    #[allow(clippy::type_complexity)]
    fn complete_single_support<'py>(
        &self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
        qd: &Bound<'py, PyAny>,
        qdd: &Bound<'py, PyAny>,
    ) -> PyResult<(
        Bound<'py, PyArray1<f64>>,
        Bound<'py, PyArray1<f64>>,
        Bound<'py, PyArray1<f64>>,
    )> {
        let (q, qd, qdd) = (
            array1_f64(q, "q")?,
            array1_f64(qd, "qd")?,
            array1_f64(qdd, "qdd")?,
        );
        let b = &self.inner;
        let s = detach(py, || b.complete_single_support(&q, &qd, &qdd))?;
        Ok((
            PyArray1::from_vec(py, s.x),
            PyArray1::from_vec(py, s.xd),
            PyArray1::from_vec(py, s.xdd),
        ))
    }

    /// The full state `(x, xd, xdd)` of double support: the front foot (leg 1) pivots on
    /// its heel at `(-l_p, 0)`, the rear foot (leg 2) on its toe at
    /// `(L_p - l_p - step, 0)`, from `q = [q_foot1, q_foot2, q_shin1, q_thigh1, q_trunk]`
    /// and rates. The rear leg closes by inverse kinematics with its knee flexion on
    /// `rear_branch`: `"flexed"` (at or above the flexion of maximum reach),
    /// `"extended"` (at or below it) or `"smallest_non_negative"` (SPEC §9).
    ///
    /// Raises OutOfReachError when the rear toe is out of the rear leg's reach,
    /// UnknownOptionError for another branch, SingularError at a straight rear leg, and
    /// DimensionError, NotFiniteError, CannotAssembleError. Runs with the GIL released.
    #[pyo3(signature = (q, qd, qdd, step, rear_branch = "flexed"))]
    #[allow(clippy::type_complexity)]
    fn complete_double_support<'py>(
        &self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
        qd: &Bound<'py, PyAny>,
        qdd: &Bound<'py, PyAny>,
        step: f64,
        rear_branch: &str,
    ) -> PyResult<(
        Bound<'py, PyArray1<f64>>,
        Bound<'py, PyArray1<f64>>,
        Bound<'py, PyArray1<f64>>,
    )> {
        let (q, qd, qdd) = (
            array1_f64(q, "q")?,
            array1_f64(qd, "qd")?,
            array1_f64(qdd, "qdd")?,
        );
        let branch = parse_branch(rear_branch).map_err(to_pyerr)?;
        let b = &self.inner;
        let s = detach(py, || {
            b.complete_double_support(&q, &qd, &qdd, step, branch)
        })?;
        Ok((
            PyArray1::from_vec(py, s.x),
            PyArray1::from_vec(py, s.xd),
            PyArray1::from_vec(py, s.xdd),
        ))
    }

    /// Single-support inverse dynamics on the flat foot of leg 1 along `(x, xd, xdd)`.
    /// Returns a dict:
    ///
    /// - `torques`: the six torques (SPEC §5 order), (6,);
    /// - `loop_forces`: loop multipliers (force on each `d` bar's free end, x and y),
    ///   (n_loop,);
    /// - `reaction`: `[fx, fy, m]`, the world ground force and the couple about the sole
    ///   point below the stance ankle, (3,);
    /// - `zmp_x`: the centre of pressure relative to the stance ankle, `m / fy` (float).
    ///
    /// With `reduced=True` it uses the reduced model of paper Eq. (22) (the stance foot's
    /// constraints eliminated; the reaction from Newton's law and the foot's balance):
    /// the same numbers on a consistent state. Runs with the GIL released.
    #[pyo3(signature = (x, xd, xdd, reduced = false))]
    fn inverse_dynamics_single_support<'py>(
        &self,
        py: Python<'py>,
        x: &Bound<'py, PyAny>,
        xd: &Bound<'py, PyAny>,
        xdd: &Bound<'py, PyAny>,
        reduced: bool,
    ) -> PyResult<Bound<'py, PyDict>> {
        let (x, xd, xdd) = (
            array1_f64(x, "x")?,
            array1_f64(xd, "xd")?,
            array1_f64(xdd, "xdd")?,
        );
        let b = &self.inner;
        let f = detach(py, || {
            let mut data = b.data();
            if reduced {
                b.inverse_dynamics_single_support_reduced(&x, &xd, &xdd, &mut data)
            } else {
                b.inverse_dynamics_single_support(&x, &xd, &xdd, &mut data)
            }
        })?;
        let d = PyDict::new(py);
        d.set_item("torques", array(py, f.torques))?;
        d.set_item("loop_forces", PyArray1::from_vec(py, f.loop_forces))?;
        d.set_item("reaction", array(py, f.reaction))?;
        d.set_item("zmp_x", f.zmp_x)?;
        Ok(d)
    }

    /// Double-support inverse dynamics (front heel of leg 1, rear toe of leg 2) along
    /// `(x, xd, xdd)` with the rear toe's horizontal reaction `rear_toe_fx` (N) prescribed
    /// (paper Eq. (36)). Returns a dict: `torques` (6,), `loop_forces` (n_loop,),
    /// `front_heel` `[fx, fy]` and `rear_toe` `[fx, fy]` (its fx the prescribed one).
    /// Runs with the GIL released.
    fn inverse_dynamics_double_support<'py>(
        &self,
        py: Python<'py>,
        x: &Bound<'py, PyAny>,
        xd: &Bound<'py, PyAny>,
        xdd: &Bound<'py, PyAny>,
        rear_toe_fx: f64,
    ) -> PyResult<Bound<'py, PyDict>> {
        let (x, xd, xdd) = (
            array1_f64(x, "x")?,
            array1_f64(xd, "xd")?,
            array1_f64(xdd, "xdd")?,
        );
        let b = &self.inner;
        let f = detach(py, || {
            let mut data = b.data();
            b.inverse_dynamics_double_support(&x, &xd, &xdd, rear_toe_fx, &mut data)
        })?;
        let d = PyDict::new(py);
        d.set_item("torques", array(py, f.torques))?;
        d.set_item("loop_forces", PyArray1::from_vec(py, f.loop_forces))?;
        d.set_item("front_heel", array(py, f.front_heel))?;
        d.set_item("rear_toe", array(py, f.rear_toe))?;
        Ok(d)
    }

    /// Constrained forward dynamics: the accelerations under `torques` (6, SPEC §5 order)
    /// with the loops and `contacts` (a list of contact names, at most one per foot; none
    /// for flight) active. Returns a dict: `xdd` (n,) and `multipliers` (loop forces first,
    /// then each contact's reaction in the order given: 3 for flat, 2 for a pivot).
    ///
    /// Raises UnknownOptionError for a bad contact name, SingularError for two contacts
    /// on one foot or a singular system. Runs with the GIL released.
    #[pyo3(
        signature = (x, xd, torques, contacts = vec!["flat1".to_owned()]),
        text_signature = "($self, x, xd, torques, contacts=['flat1'])"
    )]
    fn forward_dynamics<'py>(
        &self,
        py: Python<'py>,
        x: &Bound<'py, PyAny>,
        xd: &Bound<'py, PyAny>,
        torques: &Bound<'py, PyAny>,
        contacts: Vec<String>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let (x, xd) = (array1_f64(x, "x")?, array1_f64(xd, "xd")?);
        let torques = array1_f64(torques, "torques")?;
        let b = &self.inner;
        let f = detach(py, || {
            let contacts = parse_contacts("contacts", &contacts, true)?;
            let mut data = b.data();
            let f = b.forward_dynamics(&x, &xd, &torques, &contacts, &mut data)?;
            let what = "forward-dynamics KKT matrix (redundant constraints)";
            check_solution(what, &f.xdd)?;
            check_solution(what, &f.multipliers)?;
            Ok(f)
        })?;
        let d = PyDict::new(py);
        d.set_item("xdd", PyArray1::from_vec(py, f.xdd))?;
        d.set_item("multipliers", PyArray1::from_vec(py, f.multipliers))?;
        Ok(d)
    }

    /// A perfectly inelastic impact (SPEC §8) at configuration `x` with velocities
    /// `xd_minus`: the contacts in `after` (at most one per foot) are constrained and
    /// impulsive afterwards; those in `leaving` end here and their points must leave
    /// upwards. The default is gait 1's flat landing of foot 2 with foot 1 taking off.
    ///
    /// Returns a dict:
    /// - `xd_plus`: velocities just after, (n,); `loop_impulses`, (n_loop,);
    /// - `contacts`: per contact of `after`, in order, a dict `kind` (`"flat"`, `"heel"`,
    ///   `"toe"`), `leg` (1 or 2), `impulse` (`[ix, iy]`, plus the couple about the sole
    ///   point for a flat contact) and `cop_x` (flat: `couple / iy` relative to the ankle;
    ///   else None);
    /// - `kinetic`: `(before, after)` kinetic energies;
    /// - `foot_vy_plus`: (2, 2) array of vertical velocities after the impact,
    ///   `[[heel1, toe1], [heel2, toe2]]`;
    /// - `validity`: dict of bools `normal_impulse_positive`, `friction_cone` (with the
    ///   model's friction coefficient), `cop_inside_foot`, `leaving_upwards`.
    ///
    /// Runs with the GIL released.
    #[pyo3(
        signature = (
            x,
            xd_minus,
            after = vec!["flat2".to_owned()],
            leaving = vec!["flat1".to_owned()]
        ),
        text_signature = "($self, x, xd_minus, after=['flat2'], leaving=['flat1'])"
    )]
    fn impact<'py>(
        &self,
        py: Python<'py>,
        x: &Bound<'py, PyAny>,
        xd_minus: &Bound<'py, PyAny>,
        after: Vec<String>,
        leaving: Vec<String>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let (x, xd_minus) = (array1_f64(x, "x")?, array1_f64(xd_minus, "xd_minus")?);
        let b = &self.inner;
        let imp = detach(py, || {
            let after = parse_contacts("after", &after, true)?;
            let leaving = parse_contacts("leaving", &leaving, false)?;
            let mut data = b.data();
            b.impact(&x, &xd_minus, &after, &leaving, &mut data)
        })?;
        let mut values = imp.xd_plus.clone();
        values.extend_from_slice(&imp.loop_impulses);
        for c in &imp.contacts {
            values.extend_from_slice(&c.impulse);
            values.extend(c.cop_x);
        }
        check_result("the impact", &values, &[("x", &x), ("xd_minus", &xd_minus)])?;
        impact_dict(py, imp)
    }

    fn __repr__(&self) -> String {
        format!(
            "Biped(knee_kind='{}', n={}, n_loop={}, total_mass={})",
            self.knee_kind(),
            self.n(),
            self.n_loop(),
            Num(self.total_mass())
        )
    }
}

/// Adds the classes of this file to the module.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyBiped>()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn contact_names_round_trip() {
        for name in CONTACT_NAMES.split(", ") {
            let c = parse_contact(name).expect("known name");
            assert_eq!(contact_name(c), name);
        }
        assert_eq!(parse_contact(" Heel2 ").unwrap(), Contact::Heel(1));
        for bad in [
            "", "1", "flat", "flat0", "flat3", "knee1", "toe12", "flaté", "é",
        ] {
            assert!(
                matches!(parse_contact(bad), Err(Error::UnknownOption { .. })),
                "{bad}"
            );
        }
    }

    #[test]
    fn contacts_on_one_foot_are_refused() {
        let names = ["flat1".to_owned(), "heel1".to_owned()];
        assert!(matches!(
            parse_contacts("after", &names, true),
            Err(Error::Singular { .. })
        ));
        assert_eq!(parse_contacts("leaving", &names, false).unwrap().len(), 2);
    }

    #[test]
    fn branches_parse() {
        assert_eq!(parse_branch("flexed").unwrap(), FlexionBranch::Flexed);
        assert!(matches!(
            parse_branch("bent"),
            Err(Error::UnknownOption { .. })
        ));
    }
}
