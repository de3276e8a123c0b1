//! Control allocation for any rotor layout: the pseudo-inverse of the thrust/torque effectiveness
//! matrix built from the airframe geometry, with prioritised desaturation (thrust and roll/pitch
//! before yaw).
//!
//! With `u_i = ω_i²` the squared rotor speeds, the demand `[T, τ_x, τ_y, τ_z]` (collective thrust
//! upward, N; body torques, N·m) is linear in `u` (paper eq. 20-23):
//! `T = Σ b_i u_i`, `τ = Σ p_i × [0, 0, −b_i u_i] = Σ b_i u_i·[−y_i, x_i, 0]`,
//! `τ_z = Σ −s_i d_i u_i`. So `B u = demand` with the 4×N effectiveness matrix `B`, and
//! `u = B⁺ demand` is the least-squares (smallest-effort) solution.
//!
//! When the demand is out of reach, [`Airmode`] says what the collective thrust may do to keep the
//! torques, as PX4's MC_AIRMODE does in its mixer: without airmode the thrust may only drop
//! (roll/pitch is scaled down rather than thrust raised, e.g. at idle), with roll/pitch airmode it
//! may also rise, and with roll/pitch/yaw airmode it moves for yaw too.

use super::pid::Block;
use crate::math::Vec3;
use crate::physics::{Model, MAX_ROTORS};
use nalgebra::DMatrix;

/// Collective thrust (upward along −z_b, N) and body torque (N·m).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Demand {
    pub thrust_n: f64,
    pub torque_b_nm: Vec3,
}

impl Demand {
    fn to_array(self) -> [f64; 4] {
        [self.thrust_n, self.torque_b_nm.x, self.torque_b_nm.y, self.torque_b_nm.z]
    }
}

/// What the collective thrust may do to keep the torques (PX4's MC_AIRMODE).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Airmode {
    /// MC_AIRMODE 0: the thrust may drop to make room for roll/pitch, never rise; otherwise the
    /// roll/pitch torque is scaled down. Yaw gets what room is left.
    Off,
    /// MC_AIRMODE 1: the thrust moves either way, as little as needed, to keep roll/pitch whole.
    #[default]
    RollPitch,
    /// MC_AIRMODE 2: as `RollPitch`, and the thrust also moves to keep the yaw torque whole when
    /// that is possible.
    RollPitchYaw,
}

impl Airmode {
    /// MC_AIRMODE's value (anything above 2 is read as 2, below 1 as 0).
    pub fn from_px4(value: i32) -> Self {
        match value {
            i32::MIN..=0 => Airmode::Off,
            1 => Airmode::RollPitch,
            _ => Airmode::RollPitchYaw,
        }
    }
}

/// The rotor commands for one demand and how far the demand had to give way.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Allocation {
    /// Rotor speed commands within `[ω_min, ω_max]`, rad/s; entries past the rotor count are zero.
    pub rotor_speed_radps: [f64; MAX_ROTORS],
    /// What the commands produce (`B u`).
    pub achieved: Demand,
    /// Fraction of the roll/pitch torque delivered, in [0, 1].
    pub roll_pitch_scale: f64,
    /// Fraction of the yaw torque delivered, in [0, 1].
    pub yaw_scale: f64,
    /// Set when the collective thrust had to move (to keep roll/pitch, or because it was out of
    /// reach): the direction in which the thrust demand could not be met.
    pub thrust_block: Block,
}

/// The allocation of one airframe.
#[derive(Debug, Clone, PartialEq)]
pub struct Allocator {
    rotor_count: usize,
    /// Rows of `B`: thrust, τ_x, τ_y, τ_z; one column per rotor (failed rotors included).
    effectiveness: [[f64; MAX_ROTORS]; 4],
    /// Columns of `B⁺`: the `u` per unit thrust, τ_x, τ_y, τ_z (zero rows for failed rotors).
    pseudo_inverse: [[f64; MAX_ROTORS]; 4],
    u_min: f64,
    u_max: f64,
    /// Bit i set: rotor i + 1 is left out (failed).
    failed_mask: u16,
    /// False when the rotors left cannot make every axis: yaw is then given up.
    yaw_controlled: bool,
    airmode: Airmode,
}

/// Tolerance of the feasibility checks, in units of u = ω² (rad²/s²).
const U_TOLERANCE: f64 = 1e-6;
/// A rotor whose share of the collective thrust `|t_i|` is below this takes no part in it (a
/// failed rotor's exact zero, or round-off); `thrust_range` and `largest_roll_pitch_scale` agree.
const MIN_THRUST_SHARE: f64 = 1e-300;

/// The pseudo-inverse of the `rows` × n matrix `b` as `[[f64; MAX_ROTORS]; 4]` columns, and
/// whether it inverts `b` exactly (`B·B⁺ = I`: every row can be made).
fn pseudo_inverse_of(b: &DMatrix<f64>, n: usize) -> ([[f64; MAX_ROTORS]; 4], bool) {
    // The SVD-based pseudo-inverse; for a layout that cannot make some torque (e.g. a coaxial
    // single arm), the corresponding column is the least-squares best effort.
    let pinv = b.clone().pseudo_inverse(1e-12).expect("the pseudo-inverse of a finite matrix exists");
    let exact = (b * &pinv - DMatrix::identity(b.nrows(), b.nrows())).norm() < 1e-6;
    let mut columns = [[0.0; MAX_ROTORS]; 4];
    for (k, column) in columns.iter_mut().enumerate().take(b.nrows()) {
        for (i, value) in column.iter_mut().enumerate().take(n) {
            *value = pinv[(i, k)];
        }
    }
    (columns, exact)
}

impl Allocator {
    pub fn new(model: &Model) -> Self {
        let rotors = model.rotors();
        let mut effectiveness = [[0.0; MAX_ROTORS]; 4];
        for (i, r) in rotors.iter().enumerate() {
            let b = r.thrust_coefficient;
            effectiveness[0][i] = b;
            effectiveness[1][i] = -r.p_b_m.y * b;
            effectiveness[2][i] = r.p_b_m.x * b;
            effectiveness[3][i] = -r.spin * r.torque_coefficient;
        }
        let mut allocator = Allocator {
            rotor_count: rotors.len(),
            effectiveness,
            pseudo_inverse: [[0.0; MAX_ROTORS]; 4],
            u_min: model.rotor_min_radps.powi(2),
            u_max: model.rotor_max_radps.powi(2),
            failed_mask: 0,
            yaw_controlled: true,
            airmode: Airmode::default(),
        };
        allocator.rebuild();
        allocator
    }

    /// The same airframe with the rotors of `failed_mask` (bit i: rotor i + 1) left out of the
    /// effectiveness matrix, as PX4's control allocator does for a detected motor failure. When
    /// the rotors left cannot make all four axes (a quad X with a rotor out), yaw is given up and
    /// thrust, roll and pitch are allocated exactly (the vehicle spins, as a damaged quad does).
    pub fn without(&self, failed_mask: u16) -> Allocator {
        let mut allocator = Allocator { failed_mask, ..self.clone() };
        allocator.rebuild();
        allocator
    }

    fn rebuild(&mut self) {
        let n = self.rotor_count;
        let mask = self.failed_mask;
        let b = |rows: usize| {
            DMatrix::from_fn(
                rows,
                n,
                |row, col| if mask & (1 << col) != 0 { 0.0 } else { self.effectiveness[row][col] },
            )
        };
        let (pseudo_inverse, exact) = pseudo_inverse_of(&b(4), n);
        if exact || mask == 0 {
            self.pseudo_inverse = pseudo_inverse;
            self.yaw_controlled = true;
        } else {
            self.pseudo_inverse = pseudo_inverse_of(&b(3), n).0;
            self.yaw_controlled = false;
        }
        // The SVD leaves round-off where a failed rotor's column was zero: make it exact.
        for column in &mut self.pseudo_inverse {
            for (i, value) in column.iter_mut().enumerate().take(n) {
                if mask & (1 << i) != 0 {
                    *value = 0.0;
                }
            }
        }
    }

    /// What the thrust may do to keep the torques.
    pub fn set_airmode(&mut self, airmode: Airmode) {
        self.airmode = airmode;
    }

    pub fn airmode(&self) -> Airmode {
        self.airmode
    }

    /// Bit i set: rotor i + 1 is left out.
    pub fn failed_mask(&self) -> u16 {
        self.failed_mask
    }

    /// False when yaw was given up (too few rotors left).
    pub fn yaw_controlled(&self) -> bool {
        self.yaw_controlled
    }

    /// Whether rotor index `i` is in use (not left out as failed).
    fn in_use(&self, i: usize) -> bool {
        self.failed_mask & (1 << i) == 0
    }

    /// The most collective thrust the rotors in use can give, N.
    pub fn max_thrust_n(&self) -> f64 {
        (0..self.rotor_count).filter(|&i| self.in_use(i)).map(|i| self.effectiveness[0][i]).sum::<f64>() * self.u_max
    }

    pub fn rotor_count(&self) -> usize {
        self.rotor_count
    }

    /// `B u` for squared speeds `u`.
    pub fn effect_of_squared(&self, u: &[f64; MAX_ROTORS]) -> Demand {
        let mut rows = [0.0; 4];
        for i in 0..self.rotor_count {
            for (row, effectiveness) in rows.iter_mut().zip(&self.effectiveness) {
                *row += effectiveness[i] * u[i];
            }
        }
        Demand { thrust_n: rows[0], torque_b_nm: Vec3::new(rows[1], rows[2], rows[3]) }
    }

    /// What rotor speeds `speed_radps` produce.
    pub fn effect(&self, speed_radps: &[f64; MAX_ROTORS]) -> Demand {
        self.effect_of_squared(&std::array::from_fn(|i| speed_radps[i] * speed_radps[i]))
    }

    /// The collective thrust range `[lo, hi]` for which `t·T + a` stays within the rotor limits,
    /// or `None` if no thrust does.
    fn thrust_range(&self, a: &[f64; MAX_ROTORS]) -> Option<(f64, f64)> {
        let t = &self.pseudo_inverse[0];
        let (mut lo, mut hi) = (f64::NEG_INFINITY, f64::INFINITY);
        for i in 0..self.rotor_count {
            if !self.in_use(i) {
                continue;
            }
            let (lower, upper) = (self.u_min - a[i], self.u_max - a[i]);
            if t[i].abs() < MIN_THRUST_SHARE {
                if lower > U_TOLERANCE || upper < -U_TOLERANCE {
                    return None;
                }
            } else if t[i] > 0.0 {
                lo = lo.max(lower / t[i]);
                hi = hi.min(upper / t[i]);
            } else {
                lo = lo.max(upper / t[i]);
                hi = hi.min(lower / t[i]);
            }
        }
        (lo <= hi + U_TOLERANCE).then_some((lo, hi.max(lo)))
    }

    /// The largest α in [0, 1] for which some collective thrust (at most `thrust_cap`, if given)
    /// keeps `t·T + α·rp` within the rotor limits; 0 if none does.
    ///
    /// Each rotor bounds the thrust from below and from above by lines in α (`thrust_range`), so
    /// the feasible α of every pair of bounds is a half-line and their intersection has a closed
    /// form: no search. The bounds are met without `thrust_range`'s tolerances, so that the α found
    /// passes `thrust_range` whatever the rounding.
    fn largest_roll_pitch_scale(&self, rp: &[f64; MAX_ROTORS], thrust_cap: Option<f64>) -> f64 {
        let t = &self.pseudo_inverse[0];
        // Bounds on the thrust, `offset + α·slope`, from below and from above, as in `thrust_range`.
        let mut lower = [(0.0, 0.0); MAX_ROTORS];
        let mut upper = [(0.0, 0.0); MAX_ROTORS];
        let mut bounds = 0;
        // Every constraint is `g + α·h ≤ 0`: the largest α is the smallest −g/h over h > 0, and
        // none if some g > 0 has h ≤ 0.
        let mut alpha: f64 = 1.0;
        let mut constrain = |g: f64, h: f64| {
            if h > 0.0 {
                alpha = alpha.min(-g / h);
            } else if g > 0.0 {
                alpha = f64::NEG_INFINITY;
            }
        };
        for i in (0..self.rotor_count).filter(|&i| self.in_use(i)) {
            if t[i].abs() < MIN_THRUST_SHARE {
                // u_min ≤ α·rp ≤ u_max, whatever the thrust.
                constrain(self.u_min, -rp[i]);
                constrain(-self.u_max, rp[i]);
                continue;
            }
            let slope = -rp[i] / t[i];
            let (low, high) = if t[i] > 0.0 { (self.u_min, self.u_max) } else { (self.u_max, self.u_min) };
            lower[bounds] = (low / t[i], slope);
            upper[bounds] = (high / t[i], slope);
            bounds += 1;
        }
        for &(offset, slope) in &lower[..bounds] {
            // Below every upper bound and below the cap.
            for &(upper_offset, upper_slope) in &upper[..bounds] {
                constrain(offset - upper_offset, slope - upper_slope);
            }
            if let Some(cap) = thrust_cap {
                constrain(offset - cap, slope);
            }
        }
        alpha.max(0.0)
    }

    /// Rotor commands for `demand`. Feasible demands are met exactly. Otherwise roll/pitch torque
    /// is kept whole while the collective thrust moves as little as needed (only down without
    /// airmode); if no such thrust allows the whole roll/pitch torque, the roll/pitch torque is
    /// scaled down as little as needed; yaw gets what room is left (with roll/pitch/yaw airmode
    /// the thrust moves for it too, where one thrust fits everything).
    pub fn allocate(&self, demand: &Demand) -> Allocation {
        let n = self.rotor_count;
        let [thrust, tx, ty, tz] = demand.to_array();
        let [_, roll, pitch, yaw] = &self.pseudo_inverse;
        let rp: [f64; MAX_ROTORS] = std::array::from_fn(|i| roll[i] * tx + pitch[i] * ty);
        let y: [f64; MAX_ROTORS] = std::array::from_fn(|i| yaw[i] * tz);
        // Without airmode a thrust range that starts above the demand would raise the thrust.
        let tolerance = 1e-9 * thrust.abs().max(1.0);
        let thrust_cap = (self.airmode == Airmode::Off).then_some(thrust);
        let allowed = |range: Option<(f64, f64)>| range.filter(|r| thrust_cap.is_none_or(|cap| r.0 <= cap + tolerance));

        // With roll/pitch/yaw airmode, one thrust that fits all three torques is taken if any does.
        if self.airmode == Airmode::RollPitchYaw {
            let rpy: [f64; MAX_ROTORS] = std::array::from_fn(|i| rp[i] + y[i]);
            if let Some(range) = self.thrust_range(&rpy) {
                return self.finish(thrust, range, 1.0, &rp, 1.0, &y);
            }
        }

        // 1. Roll/pitch with the thrust that stays closest to the demand.
        let (roll_pitch_scale, range) = match allowed(self.thrust_range(&rp)) {
            Some(range) => (1.0, range),
            None => {
                let alpha = self.largest_roll_pitch_scale(&rp, thrust_cap);
                let scaled: [f64; MAX_ROTORS] = std::array::from_fn(|i| alpha * rp[i]);
                // No roll/pitch at all fits below the demand (it is under the rotors' idle
                // thrust): the idle floor raises it whatever the mode.
                let range = allowed(self.thrust_range(&scaled)).or_else(|| self.thrust_range(&scaled));
                (alpha, range.unwrap_or((0.0, 0.0)))
            }
        };

        // 2. Yaw in the room left.
        let thrust_used = thrust.clamp(range.0, range.1);
        let base: [f64; MAX_ROTORS] =
            std::array::from_fn(|i| self.pseudo_inverse[0][i] * thrust_used + roll_pitch_scale * rp[i]);
        let mut yaw_scale: f64 = 1.0;
        for i in 0..n {
            if y[i] > 0.0 {
                yaw_scale = yaw_scale.min((self.u_max - base[i]).max(0.0) / y[i]);
            } else if y[i] < 0.0 {
                yaw_scale = yaw_scale.min((self.u_min - base[i]).min(0.0) / y[i]);
            }
        }
        self.finish(thrust, range, roll_pitch_scale, &rp, yaw_scale.clamp(0.0, 1.0), &y)
    }

    /// The commands for the thrust closest to `thrust` within `range`, the roll/pitch part `rp`
    /// scaled by `roll_pitch_scale` and the yaw part `y` by `yaw_scale`.
    fn finish(
        &self,
        thrust: f64,
        range: (f64, f64),
        roll_pitch_scale: f64,
        rp: &[f64; MAX_ROTORS],
        yaw_scale: f64,
        y: &[f64; MAX_ROTORS],
    ) -> Allocation {
        let thrust_used = thrust.clamp(range.0, range.1);
        let thrust_block = if thrust_used < thrust - 1e-9 * thrust.abs().max(1.0) {
            Block::Increase
        } else if thrust_used > thrust + 1e-9 * thrust.abs().max(1.0) {
            Block::Decrease
        } else {
            Block::None
        };
        let t = &self.pseudo_inverse[0];
        let mut u = [0.0; MAX_ROTORS];
        let mut rotor_speed_radps = [0.0; MAX_ROTORS];
        for i in 0..self.rotor_count {
            if self.in_use(i) {
                u[i] = (t[i] * thrust_used + roll_pitch_scale * rp[i] + yaw_scale * y[i]).clamp(self.u_min, self.u_max);
                rotor_speed_radps[i] = u[i].sqrt();
            }
        }
        Allocation {
            rotor_speed_radps,
            achieved: self.effect_of_squared(&u),
            roll_pitch_scale,
            yaw_scale,
            thrust_block,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::airframe::Airframe;

    fn allocators() -> Vec<(&'static str, Model, Allocator)> {
        [
            ("falcon_v5", Model::try_from(&Airframe::falcon_v5()).unwrap()),
            ("quad_x", Model::try_from(&Airframe::quad_x()).unwrap()),
        ]
        .into_iter()
        .map(|(name, model)| {
            let allocator = Allocator::new(&model);
            (name, model, allocator)
        })
        .collect()
    }

    fn assert_close(name: &str, got: &Demand, want: &Demand) {
        let scale = want.thrust_n.abs().max(1.0);
        assert!((got.thrust_n - want.thrust_n).abs() < 1e-9 * scale, "{name}: thrust {got:?} vs {want:?}");
        assert!((got.torque_b_nm - want.torque_b_nm).norm() < 1e-9 * scale, "{name}: torque {got:?} vs {want:?}");
    }

    #[test]
    fn feasible_demands_are_reproduced_exactly() {
        for (name, model, allocator) in allocators() {
            let weight = model.mass_kg * model.gravity_mps2;
            for torque in [
                Vec3::zeros(),
                Vec3::new(0.5, 0.0, 0.0),
                Vec3::new(0.0, -0.4, 0.0),
                Vec3::new(0.0, 0.0, 0.1),
                Vec3::new(0.3, 0.2, -0.05),
            ] {
                let demand = Demand { thrust_n: weight, torque_b_nm: torque };
                let a = allocator.allocate(&demand);
                assert_close(name, &a.achieved, &demand);
                assert_eq!((a.roll_pitch_scale, a.yaw_scale, a.thrust_block), (1.0, 1.0, Block::None), "{name}");
                // The speeds themselves reproduce it through the physics' own thrust terms.
                let state = crate::physics::State::at_rest(Vec3::new(0.0, 0.0, -10.0), 0.0, 0.1);
                let terms = model.terms(&state, &a.rotor_speed_radps, 16.0);
                assert!((-terms.thrust_f_b.z - weight).abs() < 1e-9 * weight, "{name}");
                let tau = terms.thrust_tau_b + terms.reaction_tau_b;
                assert!((tau - torque).norm() < 1e-9 * weight, "{name}: {tau:?} vs {torque:?}");
            }
        }
    }

    #[test]
    fn commands_stay_within_limits() {
        for (name, model, allocator) in allocators() {
            for demand in [
                Demand { thrust_n: 1e4, torque_b_nm: Vec3::new(50.0, -50.0, 10.0) },
                Demand { thrust_n: -10.0, torque_b_nm: Vec3::new(-5.0, 5.0, -3.0) },
            ] {
                let a = allocator.allocate(&demand);
                for &w in &a.rotor_speed_radps[..model.rotor_count] {
                    assert!(w >= model.rotor_min_radps && w <= model.rotor_max_radps + 1e-9, "{name}: {w}");
                }
            }
        }
    }

    #[test]
    fn infeasible_yaw_keeps_thrust_and_roll_pitch() {
        for (name, model, allocator) in allocators() {
            let weight = model.mass_kg * model.gravity_mps2;
            let demand = Demand { thrust_n: weight, torque_b_nm: Vec3::new(0.3, -0.2, 5.0) };
            let a = allocator.allocate(&demand);
            assert!(a.yaw_scale < 1.0, "{name}: 5 N·m of yaw is out of reach");
            let kept = Demand { thrust_n: weight, torque_b_nm: Vec3::new(0.3, -0.2, a.achieved.torque_b_nm.z) };
            assert_close(name, &a.achieved, &kept);
            assert!(a.achieved.torque_b_nm.z > 0.0, "{name}: yaw still pushes the right way");
            assert_eq!(a.thrust_block, Block::None, "{name}");
        }
    }

    #[test]
    fn infeasible_roll_keeps_roll_pitch_ratio_and_never_exceeds_limits() {
        for (name, model, allocator) in allocators() {
            let weight = model.mass_kg * model.gravity_mps2;
            let demand = Demand { thrust_n: weight, torque_b_nm: Vec3::new(40.0, 20.0, 1.0) };
            let a = allocator.allocate(&demand);
            assert!(a.roll_pitch_scale < 1.0 && a.roll_pitch_scale > 0.0, "{name}: {}", a.roll_pitch_scale);
            let got = a.achieved.torque_b_nm;
            assert!((got.x / got.y - 2.0).abs() < 1e-6, "{name}: direction of the roll/pitch torque kept");
            assert!(a.yaw_scale < 1e-6, "{name}: no room left for yaw: {}", a.yaw_scale);
            assert!(a.achieved.thrust_n > 0.5 * weight, "{name}: thrust {}", a.achieved.thrust_n);
        }
    }

    #[test]
    fn the_roll_pitch_scale_is_the_largest_that_fits() {
        for (name, model, mut allocator) in allocators() {
            let weight = model.mass_kg * model.gravity_mps2;
            // Out of reach at any thrust, and (without airmode) out of reach below a low demand.
            let cases = [
                (Airmode::RollPitch, 1.0, Vec3::new(40.0, 20.0, 1.0)),
                (Airmode::Off, 1.0, Vec3::new(40.0, 20.0, 1.0)),
                (Airmode::Off, 0.05, Vec3::new(1.0, -0.5, 0.0)),
            ];
            for (airmode, fraction, torque) in cases {
                allocator.set_airmode(airmode);
                let demand = Demand { thrust_n: fraction * weight, torque_b_nm: torque };
                let alpha = allocator.allocate(&demand).roll_pitch_scale;
                assert!(alpha > 0.0 && alpha < 1.0, "{name} {airmode:?} {fraction}: {alpha}");
                let [_, roll, pitch, _] = &allocator.pseudo_inverse;
                let fits = |scale: f64| {
                    let rp = std::array::from_fn(|i| scale * (roll[i] * torque.x + pitch[i] * torque.y));
                    let cap = demand.thrust_n * (1.0 + 1e-9);
                    allocator.thrust_range(&rp).is_some_and(|r| airmode != Airmode::Off || r.0 <= cap)
                };
                assert!(fits(alpha), "{name} {airmode:?} {fraction}: {alpha} fits");
                assert!(!fits(alpha * (1.0 + 1e-6)), "{name} {airmode:?} {fraction}: {alpha} is the largest");
            }
        }
    }

    #[test]
    fn without_any_one_rotor_the_x8_still_makes_every_axis() {
        let model = Airframe::falcon_v5().model();
        let full = Allocator::new(&model);
        let weight = model.mass_kg * model.gravity_mps2;
        for k in 0..8 {
            let a8 = full.without(1 << k);
            assert!(a8.yaw_controlled(), "rotor {}", k + 1);
            assert!((a8.max_thrust_n() - 7.0 / 8.0 * full.max_thrust_n()).abs() < 1e-6);
            let demand = Demand { thrust_n: weight, torque_b_nm: Vec3::new(0.2, -0.1, 0.05) };
            let a = a8.allocate(&demand);
            assert_eq!(a.rotor_speed_radps[k], 0.0, "the failed rotor gets nothing");
            assert_close("falcon_v5", &a.achieved, &demand);
            assert_eq!((a.roll_pitch_scale, a.yaw_scale), (1.0, 1.0), "rotor {}: {a:?}", k + 1);
            // In a level hover the partner on the same arm takes up the lost thrust.
            let hover = a8.allocate(&Demand { thrust_n: weight, torque_b_nm: Vec3::zeros() });
            assert!(hover.rotor_speed_radps[k ^ 1] > 1.1 * model.hover_speed_radps(), "rotor {}: {hover:?}", k + 1);
        }
    }

    #[test]
    fn a_quad_without_a_rotor_gives_up_yaw_and_keeps_thrust_roll_and_pitch() {
        let model = Airframe::quad_x().model();
        let weight = model.mass_kg * model.gravity_mps2;
        let a3 = Allocator::new(&model).without(1);
        assert!(!a3.yaw_controlled());
        let demand = Demand { thrust_n: weight, torque_b_nm: Vec3::new(0.01, 0.0, 0.05) };
        let a = a3.allocate(&demand);
        assert!((a.achieved.thrust_n - weight).abs() < 1e-9 * weight, "{a:?}");
        assert!((a.achieved.torque_b_nm.x - 0.01).abs() < 1e-9 && a.achieved.torque_b_nm.y.abs() < 1e-9, "{a:?}");
    }

    #[test]
    fn without_airmode_low_thrust_scales_roll_instead_of_raising_thrust() {
        let model = Model::try_from(&Airframe::falcon_v5()).unwrap();
        let mut allocator = Allocator::new(&model);
        // At a twentieth of the weight, a roll torque of 1 N·m needs some rotors below ω_min.
        let weight = model.mass_kg * model.gravity_mps2;
        let demand = Demand { thrust_n: 0.05 * weight, torque_b_nm: Vec3::new(1.0, 0.0, 0.0) };
        let with = allocator.allocate(&demand);
        assert_eq!(with.roll_pitch_scale, 1.0, "roll/pitch airmode keeps the roll");
        assert_eq!(with.thrust_block, Block::Decrease, "... by raising the thrust");
        assert!(with.achieved.thrust_n > demand.thrust_n);
        allocator.set_airmode(Airmode::Off);
        let without = allocator.allocate(&demand);
        assert!(without.roll_pitch_scale < 1.0 && without.roll_pitch_scale > 0.0, "{without:?}");
        assert!(without.achieved.thrust_n <= demand.thrust_n * (1.0 + 1e-9), "the thrust never rises: {without:?}");
        assert!(without.achieved.torque_b_nm.x > 0.0 && without.achieved.torque_b_nm.x < 1.0);
        // At a hover thrust both modes give the same (nothing saturates).
        let hover = Demand { thrust_n: model.mass_kg * model.gravity_mps2, torque_b_nm: Vec3::new(0.3, -0.2, 0.05) };
        assert_close("falcon_v5", &allocator.allocate(&hover).achieved, &hover);
    }

    #[test]
    fn roll_pitch_yaw_airmode_moves_thrust_for_yaw() {
        let model = Model::try_from(&Airframe::falcon_v5()).unwrap();
        let mut allocator = Allocator::new(&model);
        // At a fiftieth of the weight a yaw torque needs half the rotors below ω_min.
        let weight = model.mass_kg * model.gravity_mps2;
        let demand = Demand { thrust_n: 0.02 * weight, torque_b_nm: Vec3::new(0.0, 0.0, 0.2) };
        let rp = allocator.allocate(&demand);
        assert!(rp.yaw_scale < 1.0, "{rp:?}");
        allocator.set_airmode(Airmode::RollPitchYaw);
        let rpy = allocator.allocate(&demand);
        assert_eq!(rpy.yaw_scale, 1.0, "{rpy:?}");
        assert!((rpy.achieved.torque_b_nm.z - 0.2).abs() < 1e-9, "{rpy:?}");
        assert!(rpy.achieved.thrust_n > demand.thrust_n, "the thrust rose to make room");
        assert_eq!(Airmode::from_px4(0), Airmode::Off);
        assert_eq!(Airmode::from_px4(1), Airmode::RollPitch);
        assert_eq!(Airmode::from_px4(2), Airmode::RollPitchYaw);
    }

    #[test]
    fn roll_pitch_beyond_reach_at_this_thrust_moves_thrust_not_roll() {
        let model = Model::try_from(&Airframe::falcon_v5()).unwrap();
        let allocator = Allocator::new(&model);
        // Near full thrust, a roll torque needs some rotors above ω_max: thrust gives way.
        let full = model.total_thrust_coefficient() * model.rotor_max_radps.powi(2);
        let demand = Demand { thrust_n: 0.98 * full, torque_b_nm: Vec3::new(3.0, 0.0, 0.0) };
        let a = allocator.allocate(&demand);
        assert_eq!(a.roll_pitch_scale, 1.0);
        assert_eq!(a.thrust_block, Block::Increase);
        assert!((a.achieved.torque_b_nm.x - 3.0).abs() < 1e-9);
        assert!(a.achieved.thrust_n < demand.thrust_n);
    }
}
