//! The robot: a free-floating base (body 0) carrying a serial chain of `N`
//! revolute joints (bodies 1..N).
//!
//! Geometry follows the URDF chain convention. Each body `k` has a frame
//! `F_k`; `F_0` is the base frame, in which the base attitude quaternion is
//! defined. Joint `k` (1-based) connects body `k-1` to body `k`:
//!
//! ```text
//! R_k = R_{k-1} · Rj_k · Rot(a_k, q_k)        orientation of F_k in base coordinates
//! o_k = o_{k-1} + R_{k-1} t_k                 origin of F_k (on the joint axis), base coordinates
//! ```
//!
//! with `t_k` (m) the joint origin in the parent frame, `Rj_k` the fixed
//! rotation from the parent frame to the joint frame, and `a_k` the unit
//! joint axis in the joint frame (URDF `<origin xyz rpy>` and `<axis>`).
//! `R_0 = I`, `o_0 = 0`.
//!
//! Each body has a mass `m_k` (kg) > 0, a centre of mass `c_k` in its own
//! frame (m), and an inertia `I_k` about that centre of mass in its own frame
//! (kg m²), symmetric positive definite and satisfying the triangle
//! inequality of principal moments. The end-effector is a point `p_ee` with a
//! frame `R_ee` fixed in body N.
//!
//! Magnitudes are range-checked ([`range`]): masses in `1e-30 ..= 1e30` kg,
//! every offset coordinate (joint origin, centre of mass, end-effector point)
//! at most `1e30` m, every inertia entry at most `1e90` kg m². The bounds lie
//! tens of orders of magnitude beyond any spacecraft and catch unit or scale
//! mistakes whose products (`D ~ m l²`, `S ~ det D det J*`) would leave the
//! f64 range; they do not make every product safe, so the evaluation also
//! checks its outputs (`EvalError::NonFiniteResult`).
//!
//! A [`PlanarModel<N>`](PlanarModel) is a `RobotModel<N>` (`N = 3` unless
//! said otherwise) whose motion stays in the base xy plane: every joint axis along base z, every joint origin and centre of mass
//! in one plane normal to z, and every inertia with no xz or yz products.

use crate::frames::{check_rotation, AxisKind, Mat3, Vec3};
use crate::linalg::sym3_eigenvalues;
use crate::planar_kinematics::PlanarChain;

/// Which part of the model an error is about.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Part {
    /// The base (body 0).
    Base,
    /// Link `k` (1-based: the body moved by joint `k`).
    Link(u8),
    /// Joint `k` (1-based).
    Joint(u8),
    /// The end-effector frame.
    EndEffector,
    /// The model as a whole.
    Model,
}

/// What is wrong with a part of the model.
#[derive(Clone, Copy, Debug, PartialEq)]
#[non_exhaustive]
pub enum Fault {
    /// A number is NaN or infinite.
    NonFinite,
    /// Mass (kg) is not strictly positive.
    NonPositiveMass(f64),
    /// Inertia matrix is not symmetric (largest asymmetry, kg m²).
    InertiaNotSymmetric(f64),
    /// Inertia matrix is not positive definite (smallest eigenvalue, kg m²).
    InertiaNotPositiveDefinite(f64),
    /// Principal moments violate `I_a <= I_b + I_c` (excess, kg m²).
    InertiaTriangle(f64),
    /// Joint axis is not unit (its norm).
    AxisNotUnit(f64),
    /// A fixed rotation is not a proper rotation (deviation).
    NotRotation(f64),
    /// Planar model: a joint axis is not along base z.
    AxisNotAlongZ,
    /// Planar model: an offset leaves the motion plane (z offset, m).
    OutOfPlane(f64),
    /// Planar model: an inertia has xz or yz products (kg m²).
    InertiaNotPlanar(f64),
    /// The model has no joints (`N = 0`).
    NoJoints,
    /// Mass (kg) outside [`range::MASS_MIN`] ..= [`range::MASS_MAX`].
    MassOutOfRange(f64),
    /// An offset coordinate (m) beyond [`range::LENGTH_MAX`] in magnitude.
    LengthOutOfRange(f64),
    /// An inertia entry (kg m²) beyond [`range::INERTIA_MAX`] in magnitude.
    InertiaOutOfRange(f64),
}

/// A model validation error: which part and what is wrong.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ModelError {
    /// The part at fault.
    pub part: Part,
    /// The fault.
    pub fault: Fault,
}

impl core::fmt::Display for Part {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            Part::Base => write!(f, "base"),
            Part::Link(k) => write!(f, "link {k}"),
            Part::Joint(k) => write!(f, "joint {k}"),
            Part::EndEffector => write!(f, "end-effector"),
            Part::Model => write!(f, "model"),
        }
    }
}

impl core::fmt::Display for ModelError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        write!(f, "{}: ", self.part)?;
        match self.fault {
            Fault::NonFinite => write!(f, "non-finite value"),
            Fault::NonPositiveMass(m) => write!(f, "mass must be > 0 kg (got {m})"),
            Fault::InertiaNotSymmetric(e) => {
                write!(f, "inertia not symmetric (asymmetry {e:e} kg m^2)")
            }
            Fault::InertiaNotPositiveDefinite(e) => {
                write!(
                    f,
                    "inertia not positive definite (smallest eigenvalue {e:e} kg m^2)"
                )
            }
            Fault::InertiaTriangle(e) => {
                write!(
                    f,
                    "principal moments violate the triangle inequality (by {e:e} kg m^2)"
                )
            }
            Fault::AxisNotUnit(n) => write!(f, "joint axis is not a unit vector (norm {n})"),
            Fault::NotRotation(d) => write!(
                f,
                "fixed rotation is not a proper rotation (deviation {d:e})"
            ),
            Fault::AxisNotAlongZ => write!(f, "planar model needs the joint axis along base z"),
            Fault::OutOfPlane(z) => write!(
                f,
                "planar model needs offsets in the motion plane (z offset {z} m)"
            ),
            Fault::NoJoints => write!(f, "the arm needs at least one joint"),
            Fault::InertiaNotPlanar(p) => write!(
                f,
                "planar model needs zero xz/yz inertia products (got {p:e})"
            ),
            Fault::MassOutOfRange(m) => write!(
                f,
                "mass {m:e} kg outside {:e} ..= {:e} kg",
                range::MASS_MIN,
                range::MASS_MAX
            ),
            Fault::LengthOutOfRange(l) => write!(
                f,
                "offset {l:e} m beyond {:e} m in magnitude",
                range::LENGTH_MAX
            ),
            Fault::InertiaOutOfRange(i) => write!(
                f,
                "inertia entry {i:e} kg m^2 beyond {:e} kg m^2 in magnitude",
                range::INERTIA_MAX
            ),
        }
    }
}

/// Relative tolerances used by the validators.
pub mod tol {
    /// `| |axis| - 1 |` accepted for a joint axis.
    pub const AXIS_UNIT: f64 = 1e-9;
    /// Asymmetry of an inertia matrix, relative to its largest entry.
    pub const INERTIA_SYMMETRY: f64 = 1e-9;
    /// Triangle-inequality slack, relative to the trace.
    pub const INERTIA_TRIANGLE: f64 = 1e-9;
    /// Planarity checks (m, or relative for inertia products).
    pub const PLANAR: f64 = 1e-9;
}

/// Magnitude ranges used by the validators (module doc).
pub mod range {
    /// Smallest mass (kg).
    pub const MASS_MIN: f64 = 1e-30;
    /// Largest mass (kg).
    pub const MASS_MAX: f64 = 1e30;
    /// Largest |coordinate| of an offset: joint origin, centre of mass,
    /// end-effector point (m).
    pub const LENGTH_MAX: f64 = 1e30;
    /// Largest |entry| of an inertia matrix (kg m²).
    pub const INERTIA_MAX: f64 = 1e90;
}

/// The first coordinate of `v` beyond [`range::LENGTH_MAX`] in magnitude.
fn check_length(v: &Vec3) -> Result<(), Fault> {
    match v.iter().find(|x| x.abs() > range::LENGTH_MAX) {
        Some(&x) => Err(Fault::LengthOutOfRange(x)),
        None => Ok(()),
    }
}

/// A rigid body: mass (kg), centre of mass in its own frame (m), inertia about
/// the centre of mass in its own frame (kg m²).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Body {
    mass: f64,
    com: Vec3,
    inertia: Mat3,
    /// The inertia is diagonal (principal axes along the body frame's).
    principal: bool,
    /// `[I_xx - I_zz, I_yy - I_zz]`, formed once for the rotated inertia
    /// of a principal body ([`crate::momentum`]).
    principal_offsets: [f64; 2],
}

impl Body {
    /// Validates and builds a body.
    ///
    /// # Errors
    /// A [`Fault`] (the caller attaches the [`Part`]): non-finite values,
    /// mass <= 0, a magnitude out of [`range`], inertia not symmetric / not
    /// positive definite / violating the triangle inequality.
    pub fn try_new(mass: f64, com: Vec3, inertia: Mat3) -> Result<Self, Fault> {
        if !mass.is_finite()
            || com.iter().any(|v| !v.is_finite())
            || inertia.iter().any(|v| !v.is_finite())
        {
            return Err(Fault::NonFinite);
        }
        // `mass` is finite here.
        if mass <= 0.0 {
            return Err(Fault::NonPositiveMass(mass));
        }
        if !(range::MASS_MIN..=range::MASS_MAX).contains(&mass) {
            return Err(Fault::MassOutOfRange(mass));
        }
        check_length(&com)?;
        if let Some(&i) = inertia.iter().find(|x| x.abs() > range::INERTIA_MAX) {
            return Err(Fault::InertiaOutOfRange(i));
        }
        check_inertia(&inertia)?;
        let sym = (inertia + inertia.transpose()) * 0.5;
        let principal = sym.iter().enumerate().all(|(i, v)| i % 4 == 0 || *v == 0.0);
        Ok(Body {
            mass,
            com,
            inertia: sym,
            principal,
            principal_offsets: [sym.m11 - sym.m33, sym.m22 - sym.m33],
        })
    }

    /// Mass (kg).
    pub fn mass(&self) -> f64 {
        self.mass
    }
    /// Centre of mass in the body frame (m).
    pub fn com(&self) -> &Vec3 {
        &self.com
    }
    /// Inertia about the centre of mass, body frame (kg m²).
    pub fn inertia(&self) -> &Mat3 {
        &self.inertia
    }
    /// `true` when the inertia is diagonal in the body frame.
    pub fn is_principal(&self) -> bool {
        self.principal
    }
    /// `[I_xx - I_zz, I_yy - I_zz]` of the inertia (kg m²).
    pub(crate) fn principal_offsets(&self) -> [f64; 2] {
        self.principal_offsets
    }
}

/// Checks symmetry, positive definiteness and the triangle inequality.
pub fn check_inertia(i: &Mat3) -> Result<(), Fault> {
    if i.iter().any(|v| !v.is_finite()) {
        return Err(Fault::NonFinite);
    }
    let scale = i.iter().fold(0.0_f64, |m, v| m.max(v.abs()));
    let asym = (i - i.transpose())
        .iter()
        .fold(0.0_f64, |m, v| m.max(v.abs()));
    if asym > tol::INERTIA_SYMMETRY * scale.max(f64::MIN_POSITIVE) {
        return Err(Fault::InertiaNotSymmetric(asym));
    }
    let sym = (i + i.transpose()) * 0.5;
    let [e0, e1, e2] = sym3_eigenvalues(&sym);
    if e0.is_nan() || e0 <= 0.0 {
        return Err(Fault::InertiaNotPositiveDefinite(e0));
    }
    let excess = e2 - (e0 + e1);
    if excess > tol::INERTIA_TRIANGLE * (e0 + e1 + e2) {
        return Err(Fault::InertiaTriangle(excess));
    }
    Ok(())
}

/// A revolute joint: origin in the parent frame (m), fixed rotation parent →
/// joint frame, unit axis in the joint frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Joint {
    origin: Vec3,
    rot: Mat3,
    axis: Vec3,
    /// `rot` is exactly the identity (the product with it is skipped).
    rot_is_identity: bool,
    /// The case of `axis` for [`crate::frames::turn_about`].
    axis_kind: AxisKind,
}

impl Joint {
    /// Validates and builds a joint.
    ///
    /// # Errors
    /// [`Fault::NonFinite`], [`Fault::LengthOutOfRange`],
    /// [`Fault::NotRotation`], [`Fault::AxisNotUnit`].
    pub fn try_new(origin: Vec3, rot: Mat3, axis: Vec3) -> Result<Self, Fault> {
        if origin.iter().any(|v| !v.is_finite()) || axis.iter().any(|v| !v.is_finite()) {
            return Err(Fault::NonFinite);
        }
        check_length(&origin)?;
        check_rotation(&rot).map_err(|e| match e {
            crate::frames::FrameError::NotRotation { deviation } => Fault::NotRotation(deviation),
            _ => Fault::NonFinite,
        })?;
        let n = axis.norm();
        if (n - 1.0).abs() > tol::AXIS_UNIT {
            return Err(Fault::AxisNotUnit(n));
        }
        let axis = axis / n;
        Ok(Joint {
            origin,
            rot,
            axis,
            rot_is_identity: rot == Mat3::identity(),
            axis_kind: AxisKind::of(&axis),
        })
    }

    /// A joint at `origin` with no fixed rotation.
    ///
    /// # Errors
    /// As [`Joint::try_new`].
    pub fn try_at(origin: Vec3, axis: Vec3) -> Result<Self, Fault> {
        Self::try_new(origin, Mat3::identity(), axis)
    }

    /// Joint origin in the parent frame (m).
    pub fn origin(&self) -> &Vec3 {
        &self.origin
    }
    /// Fixed rotation parent → joint frame.
    pub fn rot(&self) -> &Mat3 {
        &self.rot
    }
    /// Unit axis in the joint frame.
    pub fn axis(&self) -> &Vec3 {
        &self.axis
    }
    /// `true` when the fixed rotation is exactly the identity.
    pub fn rot_is_identity(&self) -> bool {
        self.rot_is_identity
    }
    /// The axis' case (`±e_i` or general), classified at construction.
    pub fn axis_kind(&self) -> AxisKind {
        self.axis_kind
    }
}

/// The end-effector: a point (m) and a frame fixed in the last body.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EndEffector {
    point: Vec3,
    rot: Mat3,
    /// `rot` is exactly the identity (the product with it is skipped).
    rot_is_identity: bool,
}

impl EndEffector {
    /// Validates and builds the end-effector frame.
    ///
    /// # Errors
    /// [`Fault::NonFinite`], [`Fault::LengthOutOfRange`], [`Fault::NotRotation`].
    pub fn try_new(point: Vec3, rot: Mat3) -> Result<Self, Fault> {
        if point.iter().any(|v| !v.is_finite()) {
            return Err(Fault::NonFinite);
        }
        check_length(&point)?;
        check_rotation(&rot).map_err(|e| match e {
            crate::frames::FrameError::NotRotation { deviation } => Fault::NotRotation(deviation),
            _ => Fault::NonFinite,
        })?;
        Ok(EndEffector {
            point,
            rot,
            rot_is_identity: rot == Mat3::identity(),
        })
    }

    /// End-effector point in the last body's frame (m).
    pub fn point(&self) -> &Vec3 {
        &self.point
    }
    /// Rotation from the last body's frame to the end-effector frame.
    pub fn rot(&self) -> &Mat3 {
        &self.rot
    }
    /// `true` when the end-effector rotation is exactly the identity.
    pub fn rot_is_identity(&self) -> bool {
        self.rot_is_identity
    }
    /// The end-effector frame's orientation from that of the last body,
    /// `R_N R_ee` (`R_N` itself when `R_ee` is the identity).
    #[inline]
    pub fn frame_of(&self, r_last: &Mat3) -> Mat3 {
        if self.rot_is_identity {
            *r_last
        } else {
            r_last * self.rot
        }
    }
}

/// A free-floating spacecraft-manipulator system with `N` revolute joints.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RobotModel<const N: usize> {
    base: Body,
    joints: [Joint; N],
    links: [Body; N],
    ee: EndEffector,
    total_mass: f64,
    /// `inboard_masses[j]`: the mass of the base and links `1..=j` (the
    /// bodies before joint `j + 1`), summed in chain order once here.
    inboard_masses: [f64; N],
    /// The inboard route's constants of this model (scales, the first
    /// column of `X_m`), formed once here.
    inboard: crate::inboard::ModelConstants,
}

impl<const N: usize> RobotModel<N> {
    /// Builds the model from validated parts. Parts are validated by their own
    /// constructors; this one checks the whole.
    ///
    /// # Errors
    /// With `part: Part::Model`: [`Fault::NoJoints`] for `N = 0`,
    /// [`Fault::NonFinite`] when the total mass overflows.
    pub fn try_new(
        base: Body,
        joints: [Joint; N],
        links: [Body; N],
        ee: EndEffector,
    ) -> Result<Self, ModelError> {
        if N == 0 {
            return Err(ModelError {
                part: Part::Model,
                fault: Fault::NoJoints,
            });
        }
        // Every mass is finite and > 0, so the sum is > 0; it may overflow.
        let total_mass = base.mass + links.iter().map(|b| b.mass).sum::<f64>();
        if !total_mass.is_finite() {
            return Err(ModelError {
                part: Part::Model,
                fault: Fault::NonFinite,
            });
        }
        let mut inboard_masses = [0.0; N];
        let mut m_sum = base.mass;
        for (out, link) in inboard_masses.iter_mut().zip(links.iter()) {
            *out = m_sum;
            m_sum += link.mass;
        }
        let inboard = crate::inboard::ModelConstants::of(&base, joints.first(), total_mass);
        Ok(RobotModel {
            base,
            joints,
            links,
            ee,
            total_mass,
            inboard_masses,
            inboard,
        })
    }

    /// Builds the model from raw numbers, validating each part and naming it
    /// in the error. `links[k]` is `(mass, com, inertia)` of body k+1 and
    /// `joints[k]` is `(origin, rot, axis)` of joint k+1.
    ///
    /// # Errors
    /// The first invalid part, with its [`Part`] and [`Fault`].
    pub fn try_from_parts(
        base: (f64, Vec3, Mat3),
        joints: [(Vec3, Mat3, Vec3); N],
        links: [(f64, Vec3, Mat3); N],
        ee: (Vec3, Mat3),
    ) -> Result<Self, ModelError> {
        let base = Body::try_new(base.0, base.1, base.2).map_err(|fault| ModelError {
            part: Part::Base,
            fault,
        })?;
        let mut js = [Joint {
            origin: Vec3::zeros(),
            rot: Mat3::identity(),
            axis: Vec3::z(),
            rot_is_identity: true,
            axis_kind: AxisKind::Z(1.0),
        }; N];
        let mut ls = [base; N];
        for (k, ((j_out, l_out), (j, l))) in js
            .iter_mut()
            .zip(ls.iter_mut())
            .zip(joints.iter().zip(links.iter()))
            .enumerate()
        {
            let id = u8::try_from(k + 1).unwrap_or(u8::MAX);
            *j_out = Joint::try_new(j.0, j.1, j.2).map_err(|fault| ModelError {
                part: Part::Joint(id),
                fault,
            })?;
            *l_out = Body::try_new(l.0, l.1, l.2).map_err(|fault| ModelError {
                part: Part::Link(id),
                fault,
            })?;
        }
        let ee = EndEffector::try_new(ee.0, ee.1).map_err(|fault| ModelError {
            part: Part::EndEffector,
            fault,
        })?;
        Self::try_new(base, js, ls, ee)
    }

    /// The base body.
    pub fn base(&self) -> &Body {
        &self.base
    }
    /// The joints, 1..N in order.
    pub fn joints(&self) -> &[Joint; N] {
        &self.joints
    }
    /// The links (bodies 1..N).
    pub fn links(&self) -> &[Body; N] {
        &self.links
    }
    /// The end-effector.
    pub fn ee(&self) -> &EndEffector {
        &self.ee
    }
    /// Total mass M (kg).
    pub fn total_mass(&self) -> f64 {
        self.total_mass
    }
    /// The mass before each joint (kg): entry `j` sums the base and links
    /// `1..=j` (the inboard subsystem of joint `j + 1`, [`crate::inboard`]).
    pub fn inboard_masses(&self) -> &[f64; N] {
        &self.inboard_masses
    }
    /// The inboard route's constants of this model ([`crate::inboard`]).
    pub(crate) fn inboard_constants(&self) -> &crate::inboard::ModelConstants {
        &self.inboard
    }

    /// The same model with the last body's rotational inertia replaced
    /// (used to test that S does not depend on it).
    ///
    /// # Errors
    /// As [`Body::try_new`], attributed to the last link.
    pub fn with_last_inertia(&self, inertia: Mat3) -> Result<Self, ModelError> {
        let mut m = *self;
        let id = u8::try_from(N).unwrap_or(u8::MAX);
        if let Some(last) = m.links.last_mut() {
            *last = Body::try_new(last.mass, last.com, inertia).map_err(|fault| ModelError {
                part: Part::Link(id),
                fault,
            })?;
        }
        Ok(m)
    }
}

/// A planar `N`-joint system (motion in the base xy plane, axes along base
/// z); `PlanarModel` alone is the 3-joint one.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PlanarModel<const N: usize = 3> {
    model: RobotModel<N>,
    /// The model's constant 2-D data, taken once here.
    chain: PlanarChain<N>,
}

impl<const N: usize> PlanarModel<N> {
    /// Checks that `model` is planar (see module docs).
    ///
    /// # Errors
    /// [`Fault::AxisNotAlongZ`], [`Fault::OutOfPlane`] or
    /// [`Fault::InertiaNotPlanar`] with the offending part.
    pub fn try_new(model: RobotModel<N>) -> Result<Self, ModelError> {
        let t = tol::PLANAR;
        // Orientation of each joint frame with q = 0: joint axes must map to base z
        // for every q, which holds when each R_{k-1} Rj_k a_k = ±z and the
        // rotations keep z fixed.
        let mut r = Mat3::identity();
        let plane_z = model.base.com.z;
        let check_inertia_planar =
            |inertia: &Mat3, r_base: &Mat3, part: Part| -> Result<(), ModelError> {
                let ib = r_base * inertia * r_base.transpose();
                let scale = ib.iter().fold(0.0_f64, |m, v| m.max(v.abs()));
                let p = ib.m13.abs().max(ib.m23.abs());
                if p > t * scale {
                    return Err(ModelError {
                        part,
                        fault: Fault::InertiaNotPlanar(p),
                    });
                }
                Ok(())
            };
        check_inertia_planar(&model.base.inertia, &r, Part::Base)?;
        let mut o = Vec3::zeros();
        for (k, (j, l)) in model.joints.iter().zip(model.links.iter()).enumerate() {
            let id = u8::try_from(k + 1).unwrap_or(u8::MAX);
            let rj = r * j.rot;
            let a = rj * j.axis;
            if (a.z.abs() - 1.0).abs() > t || (rj * Vec3::z()).z.abs() < 1.0 - t {
                return Err(ModelError {
                    part: Part::Joint(id),
                    fault: Fault::AxisNotAlongZ,
                });
            }
            o += r * j.origin;
            r = rj;
            let com_z = (o + r * l.com).z;
            if (com_z - plane_z).abs() > t {
                return Err(ModelError {
                    part: Part::Link(id),
                    fault: Fault::OutOfPlane(com_z - plane_z),
                });
            }
            check_inertia_planar(&l.inertia, &r, Part::Link(id))?;
        }
        let ez = (o + r * model.ee.point).z;
        if (ez - plane_z).abs() > t {
            return Err(ModelError {
                part: Part::EndEffector,
                fault: Fault::OutOfPlane(ez - plane_z),
            });
        }
        let chain = PlanarChain::new(&model);
        Ok(PlanarModel { model, chain })
    }

    /// The underlying `N`-joint model.
    pub fn model(&self) -> &RobotModel<N> {
        &self.model
    }

    /// The constant 2-D data of the planar evaluation
    /// ([`crate::planar_kinematics`]).
    pub fn chain(&self) -> &PlanarChain<N> {
        &self.chain
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn diag(a: f64, b: f64, c: f64) -> Mat3 {
        Mat3::from_diagonal(&Vec3::new(a, b, c))
    }

    #[test]
    fn rejects_each_fault_naming_the_part() {
        assert_eq!(
            Body::try_new(0.0, Vec3::zeros(), diag(1.0, 1.0, 1.0)),
            Err(Fault::NonPositiveMass(0.0))
        );
        assert_eq!(
            Body::try_new(f64::NAN, Vec3::zeros(), diag(1.0, 1.0, 1.0)),
            Err(Fault::NonFinite)
        );
        assert!(matches!(
            Body::try_new(1.0, Vec3::zeros(), diag(1.0, 1.0, 3.0)),
            Err(Fault::InertiaTriangle(_))
        ));
        assert!(matches!(
            Body::try_new(1.0, Vec3::zeros(), diag(1.0, -1.0, 1.0)),
            Err(Fault::InertiaNotPositiveDefinite(_))
        ));
        let mut asym = diag(2.0, 2.0, 2.0);
        asym[(0, 1)] = 0.1;
        assert!(matches!(
            Body::try_new(1.0, Vec3::zeros(), asym),
            Err(Fault::InertiaNotSymmetric(_))
        ));
        assert!(matches!(
            Joint::try_at(Vec3::zeros(), Vec3::new(0.0, 0.0, 2.0)),
            Err(Fault::AxisNotUnit(_))
        ));
        assert!(matches!(
            Joint::try_new(Vec3::zeros(), diag(1.0, 1.0, -1.0), Vec3::z()),
            Err(Fault::NotRotation(_))
        ));

        let good_link = (10.0, Vec3::new(0.5, 0.0, 0.0), diag(0.1, 1.0, 1.0));
        let j = (Vec3::new(1.0, 0.0, 0.0), Mat3::identity(), Vec3::z());
        let bad_axis = (
            Vec3::new(1.0, 0.0, 0.0),
            Mat3::identity(),
            Vec3::new(0.0, 1.0, 1.0),
        );
        let e = RobotModel::<2>::try_from_parts(
            (100.0, Vec3::zeros(), diag(10.0, 10.0, 10.0)),
            [j, bad_axis],
            [good_link, good_link],
            (Vec3::new(1.0, 0.0, 0.0), Mat3::identity()),
        )
        .unwrap_err();
        assert_eq!(e.part, Part::Joint(2));
        let e = RobotModel::<2>::try_from_parts(
            (100.0, Vec3::zeros(), diag(10.0, 10.0, 10.0)),
            [j, j],
            [good_link, (-1.0, Vec3::zeros(), diag(1.0, 1.0, 1.0))],
            (Vec3::new(1.0, 0.0, 0.0), Mat3::identity()),
        )
        .unwrap_err();
        assert_eq!(
            e,
            ModelError {
                part: Part::Link(2),
                fault: Fault::NonPositiveMass(-1.0)
            }
        );
    }
}
