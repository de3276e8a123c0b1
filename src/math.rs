//! Type aliases and small frame helpers shared by every module.
//!
//! Frames (docs/model.md): earth NED (`_n`), body FRD (`_b`). `q_nb` rotates body vectors into the earth
//! frame (`v_n = q_nb * v_b`), so `R_b^e = q_nb.to_rotation_matrix()` and `R_e^b` is its transpose
//! (the paper's eq. 8).

use nalgebra::{Matrix3, UnitQuaternion, Vector3};

/// A 3-vector of `f64` in whatever frame and unit its name says.
pub type Vec3 = Vector3<f64>;
/// A 3×3 matrix (inertia, rotations).
pub type Mat3 = Matrix3<f64>;
/// A unit quaternion (attitude).
pub type Quat = UnitQuaternion<f64>;

/// Roll, pitch, yaw (rad) of `q_nb`, "3-2-1" (paper eq. 3-15).
pub fn euler_rpy(q_nb: &Quat) -> Vec3 {
    let (roll, pitch, yaw) = q_nb.euler_angles();
    Vec3::new(roll, pitch, yaw)
}

/// The "3-2-1" Euler angles of an attitude with their sines and cosines, read off its rotation
/// matrix: its third row is `[−sin θ, sin φ·cos θ, cos φ·cos θ]` and its first column
/// `[cos ψ·cos θ, sin ψ·cos θ, ·]`, so beyond the angles themselves there is no trigonometry.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Euler {
    /// Roll, pitch, yaw, rad, as [`euler_rpy`] gives them.
    pub rpy: Vec3,
    /// Their sines and cosines.
    pub sin: Vec3,
    pub cos: Vec3,
}

impl Euler {
    pub fn of(q_nb: &Quat) -> Self {
        let r = q_nb.to_rotation_matrix().into_inner();
        let cos_pitch = (r[(2, 1)] * r[(2, 1)] + r[(2, 2)] * r[(2, 2)]).sqrt();
        if r[(2, 0)].abs() >= 1.0 || cos_pitch < 1e-9 {
            // Pitched ±90°: roll and yaw are not apart; nalgebra's convention.
            let rpy = euler_rpy(q_nb);
            return Euler { rpy, sin: rpy.map(f64::sin), cos: rpy.map(f64::cos) };
        }
        Euler {
            rpy: Vec3::new(r[(2, 1)].atan2(r[(2, 2)]), (-r[(2, 0)]).asin(), r[(1, 0)].atan2(r[(0, 0)])),
            sin: Vec3::new(r[(2, 1)] / cos_pitch, -r[(2, 0)], r[(1, 0)] / cos_pitch),
            cos: Vec3::new(r[(2, 2)] / cos_pitch, cos_pitch, r[(0, 0)] / cos_pitch),
        }
    }
}

/// The attitude with the given roll, pitch, yaw (rad), "3-2-1".
pub fn quat_from_rpy(roll_rad: f64, pitch_rad: f64, yaw_rad: f64) -> Quat {
    Quat::from_euler_angles(roll_rad, pitch_rad, yaw_rad)
}

/// Component-wise `x ∘ |x|` (the quadratic friction laws, paper eq. 30 and 48).
pub fn signed_square(x: &Vec3) -> Vec3 {
    x.component_mul(&x.abs())
}

/// The cosine of the tilt of `q_nb` (of the body z axis from earth vertical), in [−1, 1]: the
/// rotation matrix's R_b^e[2][2] = 1 − 2(q_x² + q_y²).
pub fn cos_tilt(q_nb: &Quat) -> f64 {
    let q = q_nb.quaternion();
    (1.0 - 2.0 * (q.i * q.i + q.j * q.j)).clamp(-1.0, 1.0)
}

/// The yaw (heading, rad) of `q_nb` alone, as [`euler_rpy`] gives it (0 at ±90° pitch), with one
/// atan2 instead of two and an asin.
pub fn yaw_rad(q_nb: &Quat) -> f64 {
    let q = q_nb.quaternion();
    // The rotation matrix's third row starts with 2(xz − wy) = −sin θ; at |sin θ| = 1 the yaw is
    // not defined and nalgebra's convention is 0.
    if (2.0 * (q.i * q.k - q.w * q.j)).abs() >= 1.0 {
        return 0.0;
    }
    (2.0 * (q.i * q.j + q.w * q.k)).atan2(1.0 - 2.0 * (q.j * q.j + q.k * q.k))
}

/// Wraps an angle to (−π, π].
pub fn wrap_pi(angle_rad: f64) -> f64 {
    // Almost every angle is in range already: no division for those.
    if -std::f64::consts::PI < angle_rad && angle_rad <= std::f64::consts::PI {
        return angle_rad;
    }
    let wrapped = (angle_rad + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI;
    if wrapped <= -std::f64::consts::PI {
        wrapped + std::f64::consts::TAU
    } else {
        wrapped
    }
}

/// True when every component is finite.
pub fn all_finite(x: &Vec3) -> bool {
    x.iter().all(|c| c.is_finite())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn euler_round_trip() {
        let q = quat_from_rpy(0.1, -0.2, 2.5);
        let rpy = euler_rpy(&q);
        assert!((rpy - Vec3::new(0.1, -0.2, 2.5)).norm() < 1e-12);
    }

    #[test]
    fn yaw_alone_is_the_euler_yaw() {
        for (roll, pitch, yaw) in
            [(0.1, -0.2, 2.5), (-1.2, 0.7, -3.1), (0.0, 0.0, std::f64::consts::PI), (2.0, 1.5, -0.4)]
        {
            let q = quat_from_rpy(roll, pitch, yaw);
            assert!((yaw_rad(&q) - euler_rpy(&q).z).abs() < 1e-12, "{roll} {pitch} {yaw}");
        }
        let straight_up = quat_from_rpy(0.3, std::f64::consts::FRAC_PI_2, 0.2);
        assert!((yaw_rad(&straight_up) - euler_rpy(&straight_up).z).abs() < 1e-6);
    }

    #[test]
    fn euler_with_sines_and_cosines_matches_the_angles() {
        let half_pi = std::f64::consts::FRAC_PI_2;
        for (roll, pitch, yaw) in [(0.1, -0.2, 2.5), (-1.2, 0.7, -3.1), (3.0, -1.5, 0.2), (0.3, half_pi, 0.2)] {
            let q = quat_from_rpy(roll, pitch, yaw);
            let e = Euler::of(&q);
            assert!((e.rpy - euler_rpy(&q)).norm() < 1e-9, "{roll} {pitch} {yaw}: {:?}", e.rpy);
            assert!((e.sin - e.rpy.map(f64::sin)).norm() < 1e-9 && (e.cos - e.rpy.map(f64::cos)).norm() < 1e-9);
        }
    }

    #[test]
    fn the_tilt_cosine_is_the_body_z_axis_on_earth_vertical() {
        for (roll, pitch, yaw) in
            [(0.0, 0.0, 1.0), (0.1, -0.2, 2.5), (-1.2, 0.7, -3.1), (3.0, -1.5, 0.2), (3.1, 0.0, 0.0)]
        {
            let q = quat_from_rpy(roll, pitch, yaw);
            let expected = q.transform_vector(&Vec3::z()).z;
            assert!((cos_tilt(&q) - expected).abs() < 1e-15, "{roll} {pitch} {yaw}");
            // Roll and pitch alone: cos θ·cos φ.
            assert!((cos_tilt(&q) - roll.cos() * pitch.cos()).abs() < 1e-12);
        }
        // Upside down, exactly −1 (and never past it).
        assert_eq!(cos_tilt(&quat_from_rpy(std::f64::consts::PI, 0.0, 0.0)), -1.0);
    }

    #[test]
    fn wrap_pi_range() {
        assert_eq!(wrap_pi(std::f64::consts::PI), std::f64::consts::PI);
        assert_eq!(wrap_pi(-std::f64::consts::PI), std::f64::consts::PI);
        assert_eq!(wrap_pi(0.3), 0.3);
        assert!((wrap_pi(3.0 * std::f64::consts::PI) - std::f64::consts::PI).abs() < 1e-12);
        assert!((wrap_pi(-0.5) + 0.5).abs() < 1e-15);
        assert!((wrap_pi(7.0) - (7.0 - std::f64::consts::TAU)).abs() < 1e-12);
    }
}
