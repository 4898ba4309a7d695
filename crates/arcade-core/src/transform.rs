//! A rigid transform stored as a rotation matrix and a translation.
//!
//! nalgebra's `Isometry3` keeps a unit quaternion; composing and applying
//! rotation matrices is cheaper in the forward-kinematics inner loop (a
//! rotation about a principal axis touches two columns only), so the hot path
//! uses this type and converts to `Isometry3` at the API boundary.

use nalgebra::{Isometry3, Matrix3, Rotation3, Translation3, UnitQuaternion, Vector3};

/// `parent_from_child`: maps points in the child frame to the parent frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Transform {
    /// Rotation matrix (orthonormal, det +1).
    pub rot: Matrix3<f64>,
    /// Translation in metres.
    pub trans: Vector3<f64>,
}

impl Default for Transform {
    fn default() -> Self {
        Self::IDENTITY
    }
}

impl Transform {
    /// The identity transform.
    pub const IDENTITY: Self = Self {
        rot: Matrix3::new(1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0),
        trans: Vector3::new(0.0, 0.0, 0.0),
    };

    /// From a translation and URDF roll-pitch-yaw angles (fixed axes X, then Y, then Z).
    pub fn from_xyz_rpy(xyz: [f64; 3], rpy: [f64; 3]) -> Self {
        let rot = Rotation3::from_euler_angles(rpy[0], rpy[1], rpy[2]);
        Self {
            rot: *rot.matrix(),
            trans: Vector3::new(xyz[0], xyz[1], xyz[2]),
        }
    }

    /// Composition `self * other` (apply `other` first).
    #[inline(always)]
    pub fn mul(&self, other: &Self) -> Self {
        Self {
            rot: self.rot * other.rot,
            trans: self.rot * other.trans + self.trans,
        }
    }

    /// Applies the transform to a point.
    #[inline(always)]
    pub fn transform_point(&self, p: &Vector3<f64>) -> Vector3<f64> {
        self.rot * p + self.trans
    }

    /// The inverse transform.
    pub fn inverse(&self) -> Self {
        let rt = self.rot.transpose();
        Self {
            rot: rt,
            trans: -(rt * self.trans),
        }
    }

    /// Converts to an nalgebra isometry.
    pub fn to_isometry(&self) -> Isometry3<f64> {
        let rot = Rotation3::from_matrix_unchecked(self.rot);
        Isometry3::from_parts(
            Translation3::from(self.trans),
            UnitQuaternion::from_rotation_matrix(&rot),
        )
    }

    /// Converts from an nalgebra isometry.
    pub fn from_isometry(iso: &Isometry3<f64>) -> Self {
        Self {
            rot: *iso.rotation.to_rotation_matrix().matrix(),
            trans: iso.translation.vector,
        }
    }

    /// Quaternion (w, x, y, z) of the rotation, w >= 0.
    pub fn quat_wxyz(&self) -> [f64; 4] {
        let q = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(self.rot));
        let (w, x, y, z) = (q.w, q.i, q.j, q.k);
        if w < 0.0 {
            [-w, -x, -y, -z]
        } else {
            [w, x, y, z]
        }
    }

    /// Right-multiplies the rotation by a rotation of `angle` about the local X axis.
    #[inline(always)]
    pub fn rotate_local_x(&mut self, s: f64, c: f64) {
        let c1 = self.rot.column(1).into_owned();
        let c2 = self.rot.column(2).into_owned();
        self.rot.set_column(1, &(c1 * c + c2 * s));
        self.rot.set_column(2, &(c2 * c - c1 * s));
    }

    /// Right-multiplies the rotation by a rotation about the local Y axis.
    #[inline(always)]
    pub fn rotate_local_y(&mut self, s: f64, c: f64) {
        let c0 = self.rot.column(0).into_owned();
        let c2 = self.rot.column(2).into_owned();
        self.rot.set_column(0, &(c0 * c - c2 * s));
        self.rot.set_column(2, &(c0 * s + c2 * c));
    }

    /// Right-multiplies the rotation by a rotation about the local Z axis.
    #[inline(always)]
    pub fn rotate_local_z(&mut self, s: f64, c: f64) {
        let c0 = self.rot.column(0).into_owned();
        let c1 = self.rot.column(1).into_owned();
        self.rot.set_column(0, &(c0 * c + c1 * s));
        self.rot.set_column(1, &(c1 * c - c0 * s));
    }
}

/// Rotation error `log(target * current^T)` as a rotation vector (axis * angle), in the base frame.
///
/// Robust for any angle in [0, pi], including matrices that are orthonormal
/// only to round-off (the trace may exceed 3 slightly).
pub fn rotation_error(target: &Matrix3<f64>, current: &Matrix3<f64>) -> Vector3<f64> {
    log_rotation(&(target * current.transpose()))
}

/// The rotation vector (axis * angle) of a rotation matrix.
pub fn log_rotation(r: &Matrix3<f64>) -> Vector3<f64> {
    // v = sin(theta) * axis, c = cos(theta).
    let v = 0.5
        * Vector3::new(
            r[(2, 1)] - r[(1, 2)],
            r[(0, 2)] - r[(2, 0)],
            r[(1, 0)] - r[(0, 1)],
        );
    let c = 0.5 * (r.trace() - 1.0);
    let s = v.norm();
    let theta = s.atan2(c);
    if c > -0.99 {
        // theta / sin(theta) is well conditioned away from pi.
        if s < 1e-12 { v } else { v * (theta / s) }
    } else {
        // Near pi: (R + R^T)/2 - c I = (1 - c) a a^T.
        let b = 0.5 * (r + r.transpose()) - Matrix3::identity() * c;
        let k = (0..3)
            .max_by(|&i, &j| b[(i, i)].total_cmp(&b[(j, j)]))
            .unwrap_or(0);
        let denom = (b[(k, k)] * (1.0 - c)).max(f64::MIN_POSITIVE).sqrt();
        let mut a: Vector3<f64> = b.column(k) / denom;
        let n = a.norm();
        if n > 0.0 {
            a /= n;
        }
        if a.dot(&v) < 0.0 {
            a = -a;
        }
        a * theta
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: &Matrix3<f64>, b: &Matrix3<f64>) -> bool {
        (a - b).abs().max() < 1e-12
    }

    #[test]
    fn local_rotations_match_nalgebra() {
        let base = Transform::from_xyz_rpy([0.1, 0.2, 0.3], [0.3, -0.5, 1.1]);
        let a = 0.7_f64;
        for (k, axis) in [Vector3::x_axis(), Vector3::y_axis(), Vector3::z_axis()]
            .into_iter()
            .enumerate()
        {
            let mut t = base;
            match k {
                0 => t.rotate_local_x(a.sin(), a.cos()),
                1 => t.rotate_local_y(a.sin(), a.cos()),
                _ => t.rotate_local_z(a.sin(), a.cos()),
            }
            let expected = base.rot * Rotation3::from_axis_angle(&axis, a).matrix();
            assert!(close(&t.rot, &expected), "axis {k}");
        }
    }

    #[test]
    fn inverse_and_isometry_round_trip() {
        let t = Transform::from_xyz_rpy([0.4, -0.2, 0.9], [1.0, 0.2, -2.0]);
        let id = t.mul(&t.inverse());
        assert!(close(&id.rot, &Matrix3::identity()));
        assert!(id.trans.norm() < 1e-12);
        let back = Transform::from_isometry(&t.to_isometry());
        assert!(close(&back.rot, &t.rot));
        assert!((back.trans - t.trans).norm() < 1e-15);
    }

    #[test]
    fn log_rotation_recovers_angles_up_to_pi() {
        for &angle in &[
            0.0,
            1e-9,
            0.3,
            2.0,
            3.1,
            std::f64::consts::PI - 1e-7,
            std::f64::consts::PI,
        ] {
            let axis = nalgebra::Unit::new_normalize(Vector3::new(0.3, -0.5, 0.8));
            let r = Rotation3::from_axis_angle(&axis, angle);
            let w = log_rotation(r.matrix());
            let back = Rotation3::from_scaled_axis(w);
            assert!(
                (back.matrix() - r.matrix()).abs().max() < 1e-9,
                "angle {angle}"
            );
            assert!((w.norm() - angle).abs() < 1e-9, "angle {angle}");
        }
    }

    #[test]
    fn rotation_error_is_zero_for_equal_and_angle_otherwise() {
        let r = Rotation3::from_euler_angles(0.1, 0.2, 0.3);
        assert!(rotation_error(r.matrix(), r.matrix()).norm() < 1e-12);
        let d = Rotation3::from_axis_angle(&Vector3::z_axis(), 0.25);
        let e = rotation_error(&(d * r).into_inner(), r.matrix());
        assert!((e - Vector3::new(0.0, 0.0, 0.25)).norm() < 1e-12);
    }
}
