//! Frames, rotations and the base-attitude quaternion.
//!
//! Conventions (fixed project-wide; every public API and message follows them):
//!
//! * The inertial frame `I` has its origin at the system centre of mass.
//! * The base attitude is a unit quaternion, Hamilton product, scalar first
//!   `[w, x, y, z]`, mapping base-frame coordinates to inertial ones:
//!   `v_I = R0 v_B`, `R0 = R(quat)`:
//!
//!   ```text
//!   R = [ 1-2(y²+z²)   2(xy-wz)     2(xz+wy)  ]
//!       [ 2(xy+wz)     1-2(x²+z²)   2(yz-wx)  ]
//!       [ 2(xz-wy)     2(yz+wx)     1-2(x²+y²)]
//!   ```
//! * Attitude kinematics with the base rate in base coordinates:
//!   `d(quat)/dt = 0.5 quat ⊗ (0, w0_B)`.
//! * `[v]x` is the cross-product matrix: `[v]x u = v × u`.

use nalgebra::{SMatrix, SVector};

/// 3-vector (m, m/s, rad/s, ... as documented where used).
pub type Vec3 = SVector<f64, 3>;
/// 6-vector; a twist is `[linear; angular]`.
pub type Vec6 = SVector<f64, 6>;
/// 3 x 3 matrix (rotations, inertias).
pub type Mat3 = SMatrix<f64, 3, 3>;

/// Tolerance on `|q| - 1` accepted by [`Attitude::try_new`].
pub const UNIT_NORM_TOL: f64 = 1e-6;
/// Tolerance on `R^T R - I` (max abs entry) for a rotation matrix.
pub const ORTHONORMAL_TOL: f64 = 1e-9;

/// Errors of frame quantities.
#[derive(Clone, Copy, Debug, PartialEq)]
#[non_exhaustive]
pub enum FrameError {
    /// A component is NaN or infinite.
    NonFinite,
    /// The quaternion norm is too far from one (norm given).
    NotUnit {
        /// Norm of the rejected quaternion.
        norm: f64,
    },
    /// The quaternion is (close to) zero and has no direction.
    ZeroNorm,
    /// A matrix that should be a proper rotation is not (max deviation given).
    NotRotation {
        /// Largest absolute entry of `R^T R - I`, or `|det R - 1|`.
        deviation: f64,
    },
}

impl core::fmt::Display for FrameError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            FrameError::NonFinite => write!(f, "non-finite component"),
            // Debug form: the shortest round trip (1e-300, not 300 zeros)
            FrameError::NotUnit { norm } => write!(f, "quaternion is not unit (norm {norm:?})"),
            FrameError::ZeroNorm => write!(f, "quaternion has zero norm"),
            FrameError::NotRotation { deviation } => {
                write!(
                    f,
                    "matrix is not a proper rotation (deviation {deviation:e})"
                )
            }
        }
    }
}

/// Cross-product matrix `[v]x`, so that `skew(v) * u == v.cross(&u)`.
#[inline]
pub fn skew(v: &Vec3) -> Mat3 {
    Mat3::new(0.0, -v.z, v.y, v.z, 0.0, -v.x, -v.y, v.x, 0.0)
}

/// Rotation by `angle` (rad) about the unit vector `axis` (Rodrigues):
/// `R = cos(a) I + sin(a) [k]x + (1 - cos(a)) k kᵀ` (for a unit `k` this is
/// `I + sin(a) [k]x + (1 - cos(a)) [k]x²`).
#[inline]
pub fn rot_axis_angle(axis: &Vec3, angle: f64) -> Mat3 {
    let (s, c) = libm::sincos(angle);
    rot_axis_sincos(axis, s, c)
}

/// [`rot_axis_angle`] from the angle's sine `s` and cosine `c`, entry by
/// entry: `R_ij = c δ_ij + (1 - c) k_i k_j - s ε_ijl k_l`.
#[inline]
pub fn rot_axis_sincos(axis: &Vec3, s: f64, c: f64) -> Mat3 {
    let (x, y, z) = (axis.x, axis.y, axis.z);
    let t = 1.0 - c;
    let (tx, ty, tz) = (t * x, t * y, t * z);
    let (sx, sy, sz) = (s * x, s * y, s * z);
    let (txy, txz, tyz) = (tx * y, tx * z, ty * z);
    Mat3::new(
        c + tx * x,
        txy - sz,
        txz + sy,
        txy + sz,
        c + ty * y,
        tyz - sx,
        txz - sy,
        tyz + sx,
        c + tz * z,
    )
}

/// `r · Rot(axis, angle)` from the angle's sine `s` and cosine `c`. For an
/// axis that is exactly `±e_i` (the common joint axes) only the two
/// columns of `r` normal to it turn (12 products instead of a 3 x 3 matrix
/// product); any other unit axis takes the general product.
#[inline]
pub fn mul_rot_axis(r: &Mat3, axis: &Vec3, s: f64, c: f64) -> Mat3 {
    turn_about_axis(r, axis, s, c).0
}

/// `(r · Rot(axis, angle), r · axis)`: [`mul_rot_axis`] together with the
/// axis in `r`'s outer frame, which for an axis `±e_i` is `±` column i of
/// `r` (a pick, no products).
#[inline(always)]
pub fn turn_about_axis(r: &Mat3, axis: &Vec3, s: f64, c: f64) -> (Mat3, Vec3) {
    turn_about(r, axis, AxisKind::of(axis), s, c)
}

/// Which case of [`turn_about_axis`] a unit axis takes: exactly `±e_x`,
/// `±e_y`, `±e_z` (the sign held) or any other direction. A model
/// classifies its joint axes once ([`crate::model::Joint::axis_kind`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum AxisKind {
    /// `sign · e_x`, `sign = ±1`.
    X(f64),
    /// `sign · e_y`.
    Y(f64),
    /// `sign · e_z`.
    Z(f64),
    /// Any other unit axis.
    General,
}

impl AxisKind {
    /// The case of `axis` (exact comparisons: `±e_i` only when the other
    /// two components are zero and this one is `±1`).
    pub fn of(axis: &Vec3) -> Self {
        let (x, y, z) = (axis.x, axis.y, axis.z);
        if y == 0.0 && z == 0.0 && x.abs() == 1.0 {
            AxisKind::X(x)
        } else if x == 0.0 && z == 0.0 && y.abs() == 1.0 {
            AxisKind::Y(y)
        } else if x == 0.0 && y == 0.0 && z.abs() == 1.0 {
            AxisKind::Z(z)
        } else {
            AxisKind::General
        }
    }
}

/// [`turn_about_axis`] with the axis' case already known (`kind` must be
/// `AxisKind::of(axis)`).
#[inline(always)]
pub fn turn_about(r: &Mat3, axis: &Vec3, kind: AxisKind, s: f64, c: f64) -> (Mat3, Vec3) {
    // Rot(e_i, a) e_j = c e_j + s e_l, Rot(e_i, a) e_l = -s e_j + c e_l for
    // (i, j, l) a cyclic order of (x, y, z).
    let turn = |a: [f64; 3], b: [f64; 3], s: f64| {
        (
            [
                a[0] * c + b[0] * s,
                a[1] * c + b[1] * s,
                a[2] * c + b[2] * s,
            ],
            [
                b[0] * c - a[0] * s,
                b[1] * c - a[1] * s,
                b[2] * c - a[2] * s,
            ],
        )
    };
    let signed = |v: [f64; 3], sign: f64| Vec3::new(v[0] * sign, v[1] * sign, v[2] * sign);
    let [c0, c1, c2] = r.data.0;
    match kind {
        AxisKind::X(x) => {
            let (n1, n2) = turn(c1, c2, x * s);
            (Mat3::from([c0, n1, n2]), signed(c0, x))
        }
        AxisKind::Y(y) => {
            let (n2, n0) = turn(c2, c0, y * s);
            (Mat3::from([n0, c1, n2]), signed(c1, y))
        }
        AxisKind::Z(z) => {
            let (n0, n1) = turn(c0, c1, z * s);
            (Mat3::from([n0, n1, c2]), signed(c2, z))
        }
        AxisKind::General => (r * rot_axis_sincos(axis, s, c), r * axis),
    }
}

/// Rotation by `theta` (rad) about z.
#[inline]
pub fn rot_z(theta: f64) -> Mat3 {
    let (s, c) = (libm::sin(theta), libm::cos(theta));
    Mat3::new(c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0)
}

/// Rotation matrix from roll-pitch-yaw (URDF convention: `Rz(yaw) Ry(pitch) Rx(roll)`).
pub fn rot_rpy(roll: f64, pitch: f64, yaw: f64) -> Mat3 {
    let x = Vec3::new(1.0, 0.0, 0.0);
    let y = Vec3::new(0.0, 1.0, 0.0);
    rot_z(yaw) * rot_axis_angle(&y, pitch) * rot_axis_angle(&x, roll)
}

/// Checks that `r` is a proper rotation matrix (orthonormal, det +1).
pub fn check_rotation(r: &Mat3) -> Result<(), FrameError> {
    if r.iter().any(|v| !v.is_finite()) {
        return Err(FrameError::NonFinite);
    }
    let e = r.transpose() * r - Mat3::identity();
    let dev = e.iter().fold(0.0_f64, |m, v| m.max(v.abs()));
    let det_dev = (r.determinant() - 1.0).abs();
    let deviation = dev.max(det_dev);
    if deviation > ORTHONORMAL_TOL {
        return Err(FrameError::NotRotation { deviation });
    }
    Ok(())
}

/// Base attitude: a unit quaternion `[w, x, y, z]` (Hamilton, scalar first)
/// mapping base coordinates to inertial coordinates.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Attitude {
    w: f64,
    x: f64,
    y: f64,
    z: f64,
}

impl Attitude {
    /// The identity attitude (base frame aligned with the inertial frame).
    pub const IDENTITY: Attitude = Attitude {
        w: 1.0,
        x: 0.0,
        y: 0.0,
        z: 0.0,
    };

    /// Validates a quaternion `[w, x, y, z]`: finite, `| |q| - 1 | <= UNIT_NORM_TOL`.
    /// The accepted value is renormalised exactly.
    ///
    /// # Errors
    /// [`FrameError::NonFinite`], [`FrameError::NotUnit`].
    pub fn try_new(wxyz: [f64; 4]) -> Result<Self, FrameError> {
        let n = norm4(&wxyz)?;
        if (n - 1.0).abs() > UNIT_NORM_TOL {
            return Err(FrameError::NotUnit { norm: n });
        }
        Ok(Self::scaled(wxyz, 1.0 / n))
    }

    /// Normalises any finite quaternion whose norm is at least `min_norm`.
    ///
    /// # Errors
    /// [`FrameError::NonFinite`], [`FrameError::ZeroNorm`] when `|q| < min_norm`.
    pub fn normalize(wxyz: [f64; 4], min_norm: f64) -> Result<Self, FrameError> {
        let n = norm4(&wxyz)?;
        // NaN `min_norm` rejects everything; `n` itself is finite here.
        if min_norm.is_nan() || n < min_norm || n == 0.0 {
            return Err(FrameError::ZeroNorm);
        }
        Ok(Self::scaled(wxyz, 1.0 / n))
    }

    fn scaled(q: [f64; 4], s: f64) -> Self {
        let [w, x, y, z] = q;
        Attitude {
            w: w * s,
            x: x * s,
            y: y * s,
            z: z * s,
        }
    }

    /// Rotation by `theta` (rad) about the inertial z axis (planar base angle).
    pub fn from_rot_z(theta: f64) -> Self {
        let h = 0.5 * theta;
        Attitude {
            w: libm::cos(h),
            x: 0.0,
            y: 0.0,
            z: libm::sin(h),
        }
    }

    /// Rotation by `angle` (rad) about a unit `axis`. The axis is normalised;
    /// a zero axis gives the identity. A non-finite axis or angle gives a
    /// non-finite attitude (see [`Attitude::is_finite`]), which the
    /// evaluation entry points reject, rather than a plausible-looking one.
    pub fn from_axis_angle(axis: &Vec3, angle: f64) -> Self {
        let n = axis.norm();
        if !n.is_finite() {
            return Attitude {
                w: f64::NAN,
                x: f64::NAN,
                y: f64::NAN,
                z: f64::NAN,
            };
        }
        if n <= 0.0 {
            return Self::IDENTITY;
        }
        let h = 0.5 * angle;
        let s = libm::sin(h) / n;
        Attitude {
            w: libm::cos(h),
            x: axis.x * s,
            y: axis.y * s,
            z: axis.z * s,
        }
    }

    /// Components `[w, x, y, z]`.
    #[inline]
    pub fn wxyz(&self) -> [f64; 4] {
        [self.w, self.x, self.y, self.z]
    }

    /// `R0`, mapping base coordinates to inertial ones.
    #[inline]
    pub fn rotation(&self) -> Mat3 {
        let (w, x, y, z) = (self.w, self.x, self.y, self.z);
        Mat3::new(
            1.0 - 2.0 * (y * y + z * z),
            2.0 * (x * y - w * z),
            2.0 * (x * z + w * y),
            2.0 * (x * y + w * z),
            1.0 - 2.0 * (x * x + z * z),
            2.0 * (y * z - w * x),
            2.0 * (x * z - w * y),
            2.0 * (y * z + w * x),
            1.0 - 2.0 * (x * x + y * y),
        )
    }

    /// Hamilton product `self ⊗ other`.
    #[inline]
    pub fn mul(&self, o: &Attitude) -> Attitude {
        let [w, x, y, z] = hamilton(self.wxyz(), o.wxyz());
        Attitude { w, x, y, z }
    }

    /// Conjugate (the inverse rotation).
    #[inline]
    pub fn conjugate(&self) -> Attitude {
        Attitude {
            w: self.w,
            x: -self.x,
            y: -self.y,
            z: -self.z,
        }
    }

    /// `d(quat)/dt = 0.5 quat ⊗ (0, w0_B)`, with `omega0_body` in rad/s, base frame.
    #[inline]
    pub fn derivative(&self, omega0_body: &Vec3) -> [f64; 4] {
        let d = hamilton(
            self.wxyz(),
            [0.0, omega0_body.x, omega0_body.y, omega0_body.z],
        );
        [0.5 * d[0], 0.5 * d[1], 0.5 * d[2], 0.5 * d[3]]
    }

    /// Rotation angle (rad, in `[0, pi]`) between two attitudes; `q` and `-q` are the same.
    pub fn angle_to(&self, o: &Attitude) -> f64 {
        let d = self.w * o.w + self.x * o.x + self.y * o.y + self.z * o.z;
        2.0 * libm::acos(d.abs().min(1.0))
    }

    /// Planar base angle (rad, in `(-pi, pi]`) of an attitude about z:
    /// `atan2(R_10, R_00)`.
    pub fn yaw_z(&self) -> f64 {
        let (w, x, y, z) = (self.w, self.x, self.y, self.z);
        libm::atan2(2.0 * (x * y + w * z), 1.0 - 2.0 * (y * y + z * z))
    }

    /// `true` when every component is finite. Always true for attitudes from
    /// [`Attitude::try_new`] and [`Attitude::normalize`]; the infallible
    /// constructors ([`Attitude::from_rot_z`], [`Attitude::from_axis_angle`])
    /// give a non-finite attitude for a non-finite angle, which the
    /// evaluation entry points reject.
    #[inline]
    pub fn is_finite(&self) -> bool {
        self.w.is_finite() && self.x.is_finite() && self.y.is_finite() && self.z.is_finite()
    }
}

impl Default for Attitude {
    fn default() -> Self {
        Self::IDENTITY
    }
}

/// Hamilton product of `[w, x, y, z]` quaternions.
#[inline]
pub fn hamilton(a: [f64; 4], b: [f64; 4]) -> [f64; 4] {
    let [aw, ax, ay, az] = a;
    let [bw, bx, by, bz] = b;
    [
        aw * bw - ax * bx - ay * by - az * bz,
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
    ]
}

/// Euclidean norm of a finite quaternion, scaled so that components up to
/// `f64::MAX` do not overflow.
fn norm4(q: &[f64; 4]) -> Result<f64, FrameError> {
    if q.iter().any(|v| !v.is_finite()) {
        return Err(FrameError::NonFinite);
    }
    let m = q.iter().fold(0.0_f64, |m, v| m.max(v.abs()));
    if m == 0.0 {
        return Ok(0.0);
    }
    Ok(m * libm::sqrt(q.iter().map(|v| (v / m) * (v / m)).sum::<f64>()))
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    #[test]
    fn quaternion_matches_rodrigues() {
        let axis = Vec3::new(1.0, -2.0, 0.5).normalize();
        let q = Attitude::from_axis_angle(&axis, 0.7);
        assert_relative_eq!(q.rotation(), rot_axis_angle(&axis, 0.7), epsilon = 1e-14);
        // 90 deg about z maps base x to inertial y.
        let r = Attitude::from_rot_z(core::f64::consts::FRAC_PI_2).rotation();
        assert_relative_eq!(r * Vec3::x(), Vec3::y(), epsilon = 1e-15);
    }

    #[test]
    fn rotation_products_about_any_axis() {
        let r = rot_rpy(0.3, -1.1, 2.0);
        let axes = [
            Vec3::x(),
            -Vec3::x(),
            Vec3::y(),
            -Vec3::y(),
            Vec3::z(),
            -Vec3::z(),
            Vec3::new(1.0, -2.0, 0.5).normalize(),
        ];
        for axis in axes {
            for a in [0.0_f64, 0.7, -2.9] {
                let (s, c) = (libm::sin(a), libm::cos(a));
                // Rodrigues against nalgebra's own rotation, and the
                // specialised product against the full one.
                let na =
                    nalgebra::Rotation3::from_axis_angle(&nalgebra::Unit::new_unchecked(axis), a);
                assert_relative_eq!(rot_axis_sincos(&axis, s, c), *na.matrix(), epsilon = 1e-15);
                assert_relative_eq!(
                    mul_rot_axis(&r, &axis, s, c),
                    r * na.matrix(),
                    epsilon = 1e-15
                );
            }
        }
    }

    #[test]
    fn product_composes_rotations() {
        let a = Attitude::from_axis_angle(&Vec3::new(0.3, 0.2, 1.0), 0.4);
        let b = Attitude::from_axis_angle(&Vec3::new(-1.0, 0.5, 0.1), 1.1);
        assert_relative_eq!(
            a.mul(&b).rotation(),
            a.rotation() * b.rotation(),
            epsilon = 1e-14
        );
    }

    #[test]
    fn derivative_is_body_rate() {
        // Finite difference of R(q(t)) against R [w]x (body rate).
        let q = Attitude::from_axis_angle(&Vec3::new(0.3, 0.2, 1.0), 0.4);
        let w = Vec3::new(0.1, -0.3, 0.2);
        let dt = 1e-7;
        let d = q.derivative(&w);
        let raw = [
            q.w + d[0] * dt,
            q.x + d[1] * dt,
            q.y + d[2] * dt,
            q.z + d[3] * dt,
        ];
        let q2 = Attitude::normalize(raw, 0.5).unwrap();
        let rdot = (q2.rotation() - q.rotation()) / dt;
        assert_relative_eq!(rdot, q.rotation() * skew(&w), epsilon = 1e-6);
    }

    #[test]
    fn rejects_bad_quaternions() {
        assert_eq!(
            Attitude::try_new([f64::NAN, 0.0, 0.0, 0.0]),
            Err(FrameError::NonFinite)
        );
        assert!(matches!(
            Attitude::try_new([1.1, 0.0, 0.0, 0.0]),
            Err(FrameError::NotUnit { .. })
        ));
        assert_eq!(
            Attitude::normalize([0.0; 4], 1e-3),
            Err(FrameError::ZeroNorm)
        );
        assert!(check_rotation(&(Mat3::identity() * 1.01)).is_err());
        assert!(check_rotation(&rot_rpy(0.1, 0.2, 0.3)).is_ok());
    }
}
