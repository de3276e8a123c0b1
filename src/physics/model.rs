//! The vehicle model: parameters (the validated domain type built from an airframe file) and the
//! forces and torques of the model, term by term (docs/model.md).
//!
//! Every term keeps the paper's name and equation number; signs are the consistent NED/FRD form of
//! docs/model.md. Where that form departs from the printed paper, the comment says why and a test in
//! `physics::tests` shows it.

use super::effects::Effects;
use super::state::{Inputs, State};
use crate::math::{signed_square, Mat3, Vec3};
use wide::{f64x2, CmpLe};

/// The most rotors one vehicle may have (fixed-size arrays keep the step allocation-free).
pub const MAX_ROTORS: usize = 12;

/// One propulsion unit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rotor {
    /// Hub position in the body frame, m (paper eq. 22).
    pub p_b_m: Vec3,
    /// Spin: +1 clockwise seen from above (spin vector along +z_b), −1 counter-clockwise.
    pub spin: f64,
    /// Thrust coefficient b_i, N·s² (eq. 20).
    pub thrust_coefficient: f64,
    /// Reaction-torque coefficient d_i, N·m·s² (eq. 23).
    pub torque_coefficient: f64,
    /// True for the lower rotor of a coaxial pair (in the upper rotor's wake).
    pub lower: bool,
}

/// Blade-flapping lumped parameters (eq. 32-33), dimensionless.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Flapping {
    pub a_1c: f64,
    pub a_1s: f64,
    pub b_1: f64,
    pub b_2: f64,
}

/// A model that cannot be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ModelError {
    #[error("the inertia tensor must be finite, symmetric and positive definite, got {0:?}")]
    Inertia(Mat3),
}

/// The body's inertia tensor about the CG, kg·m², and its inverse, kept in step: the only way to
/// make one is [`BodyInertia::new`], which checks the tensor.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BodyInertia {
    kgm2: Mat3,
    inverse: Mat3,
}

impl BodyInertia {
    /// Checks that `kgm2` is finite, symmetric and positive definite, and inverts it.
    pub fn new(kgm2: Mat3) -> Result<Self, ModelError> {
        let symmetric = (kgm2 - kgm2.transpose()).abs().max() <= 1e-12 * kgm2.abs().max();
        let inverse = kgm2
            .iter()
            .all(|c| c.is_finite())
            .then_some(kgm2)
            .filter(|_| symmetric)
            .filter(|m| m.cholesky().is_some())
            .and_then(|m| m.try_inverse())
            .filter(|inv| inv.iter().all(|c| c.is_finite()))
            .ok_or(ModelError::Inertia(kgm2))?;
        Ok(BodyInertia { kgm2, inverse })
    }

    /// The tensor, kg·m².
    pub fn kgm2(&self) -> &Mat3 {
        &self.kgm2
    }

    /// Its inverse, 1/(kg·m²).
    pub fn inverse(&self) -> &Mat3 {
        &self.inverse
    }
}

/// Everything the physics needs to know about one vehicle. Built from an airframe by
/// `Model::try_from(&airframe)`.
#[derive(Debug, Clone, PartialEq)]
pub struct Model {
    pub mass_kg: f64,
    /// Body inertia about the CG (eq. 41), with its inverse; change it with [`Model::set_inertia`].
    pub inertia: BodyInertia,
    /// CG height above ground when resting on the landing gear, m.
    pub gear_height_m: f64,
    pub rotor_count: usize,
    pub rotors: [Rotor; MAX_ROTORS],
    /// Motor + propeller inertia I_r, kg·m² (eq. 27).
    pub rotor_inertia_kgm2: f64,
    pub rotor_radius_m: f64,
    pub rotor_min_radps: f64,
    pub rotor_max_radps: f64,
    /// Motor time constant τ_m, s.
    pub motor_time_constant_s: f64,
    /// b_w, N·m·s² (eq. 30).
    pub angular_friction: Vec3,
    /// b_v, N·s²/m² (eq. 48).
    pub linear_friction: Vec3,
    pub flapping: Flapping,
    /// K_I, K_T1, K_P, N·s/m per rotor (eq. 34, 35, 37); K_T2 for the fast form (eq. 36).
    pub k_rotor_drag: f64,
    pub k_translational_1: f64,
    pub k_translational_2: f64,
    pub k_profile_drag: f64,
    pub gravity_mps2: f64,
    pub air_density_kgpm3: f64,
    /// Lower-rotor thrust factor κ (`coaxial_interference`).
    pub coaxial_kappa: f64,
    /// Earth-frame air velocity (where the air moves toward), m/s (`wind`): the mean wind.
    pub wind_n_mps: Vec3,
    /// Dryden turbulence intensity σ_u on top of the mean wind, m/s (`wind`; 0: none). The gust
    /// itself is an input of the step (`Inputs::gust_n_mps`, from `physics::wind::Turbulence`).
    pub turbulence_mps: f64,
    /// The battery (the airframe's `[battery]` table); `None`: a constant voltage.
    pub battery: Option<super::battery::BatteryConfig>,
    /// Thrust sensitivity to battery voltage k_v, 1/V, and its reference V_ref, V (`battery_sag`).
    pub battery_k_v: f64,
    pub battery_v_ref: f64,
    /// The CG's offset from the geometric centre, body frame, m. Already folded into every rotor's
    /// `p_b_m` (taken from the CG); kept so that the offset can be read and changed.
    pub cg_offset_b_m: Vec3,
    /// Pure delay between a rotor command and the motor's response, s (applied by
    /// `physics::actuator::CommandDelay` before the motor model).
    pub actuator_delay_s: f64,
    /// Constant IMU offsets the simulated sensors add, body frame: accelerometer (m/s²), gyro (rad/s).
    pub accel_bias_b_mps2: Vec3,
    pub gyro_bias_b_radps: Vec3,
    pub effects: Effects,
}

/// The force (body frame, N) and torque (body frame, N·m) of every term of the model, as they act on
/// the body. Summing them gives the right-hand sides of eq. 41 and 49; a switched-off effect is zero.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Terms {
    /// Σ f_i (eq. 42-43).
    pub thrust_f_b: Vec3,
    /// Σ p_i × f_i (eq. 21).
    pub thrust_tau_b: Vec3,
    /// [0, 0, τ_z] (eq. 23).
    pub reaction_tau_b: Vec3,
    /// −ω × L_r (eq. 25-29, as it acts on the body).
    pub gyroscopic_tau_b: Vec3,
    /// −b_w ∘ ω ∘ |ω| (eq. 30).
    pub angular_friction_tau_b: Vec3,
    /// −b_v ∘ v ∘ |v| (eq. 48).
    pub linear_friction_f_b: Vec3,
    /// −Σ δ_i and −Σ p_i × δ_i (eq. 31-33, 38-39).
    pub flapping_f_b: Vec3,
    pub flapping_tau_b: Vec3,
    /// −Σ K_I·v_p and its moments (eq. 34, 39).
    pub rotor_drag_f_b: Vec3,
    pub rotor_drag_tau_b: Vec3,
    /// −Σ D_T and its moments (eq. 35-36, 39).
    pub translational_drag_f_b: Vec3,
    pub translational_drag_tau_b: Vec3,
    /// −Σ K_P·v_p and its moments (eq. 37, 39).
    pub profile_drag_f_b: Vec3,
    pub profile_drag_tau_b: Vec3,
}

impl Terms {
    /// The non-gravitational force on the body, N (what an accelerometer feels, times m).
    pub fn force_b(&self) -> Vec3 {
        // The terms of the rotor pass (thrust, blade flapping) come last, so that the additions
        // of the others need not wait for that pass.
        (self.linear_friction_f_b + self.rotor_drag_f_b + self.translational_drag_f_b + self.profile_drag_f_b)
            + (self.thrust_f_b + self.flapping_f_b)
    }

    /// The external torque on the body, N·m (eq. 41 without the −ω × Iω term).
    pub fn torque_b(&self) -> Vec3 {
        // As in `force_b`, the terms of the rotor pass come last.
        (self.angular_friction_tau_b + self.rotor_drag_tau_b + self.translational_drag_tau_b + self.profile_drag_tau_b)
            + ((self.thrust_tau_b + self.flapping_tau_b) + (self.reaction_tau_b + self.gyroscopic_tau_b))
    }
}

/// What the terms need that holds still over one physics step, derived from the model and the
/// step's inputs once ([`Model::step_constants`]) so that the four RK4 stages compute only what
/// moves with the state.
///
/// Derived for every step rather than kept in [`Model`]: the model's fields are public and are
/// changed in place (system identification sets coefficients, tests switch effects), and a copy
/// made at construction would silently go stale.
#[derive(Debug, Clone, Copy)]
pub(crate) struct StepConstants {
    /// Per rotor, b_i times the thrust factors that do not move with the state (coaxial
    /// interference κ, battery sag), N·s².
    thrust_scale_ns2: [f64; MAX_ROTORS],
    /// Σ p_i, m: the moment arm of a force that is the same at every rotor (the K terms).
    p_sum_b_m: Vec3,
    /// The air's velocity, NED: the mean wind plus the step's turbulence gust, m/s (`wind`).
    air_n_mps: Vec3,
    /// −A_1c/r and A_1s/r (eq. 32), 1/m.
    flapping_a_1c_per_m: f64,
    flapping_a_1s_per_m: f64,
    /// 1/τ_m, 1/s (the motor lag's rate).
    pub(crate) inverse_motor_time_constant_per_s: f64,
    /// 1/m, 1/kg.
    pub(crate) inverse_mass_per_kg: f64,
}

impl Model {
    /// Replaces the body inertia (kg·m²) after checking it; the inverse follows.
    pub fn set_inertia(&mut self, kgm2: Mat3) -> Result<(), ModelError> {
        self.inertia = BodyInertia::new(kgm2)?;
        Ok(())
    }

    /// The rotors in use.
    pub fn rotors(&self) -> &[Rotor] {
        &self.rotors[..self.rotor_count]
    }

    /// Σ b_i, N·s².
    pub fn total_thrust_coefficient(&self) -> f64 {
        self.rotors().iter().map(|r| r.thrust_coefficient).sum()
    }

    /// The common rotor speed that balances gravity in level flight, ideal rotors, rad/s.
    pub fn hover_speed_radps(&self) -> f64 {
        (self.mass_kg * self.gravity_mps2 / self.total_thrust_coefficient()).sqrt()
    }

    /// The factor on rotor i's thrust from the beyond-paper effects (ground effect, coaxial
    /// interference, battery sag), given the rotor's height above ground.
    pub fn thrust_factor(&self, rotor: &Rotor, rotor_height_m: f64, vbat_v: f64) -> f64 {
        // A switched-off effect contributes an exact 1.0.
        let ground =
            if self.effects.ground_effect { ground_effect_factor(self.rotor_radius_m, rotor_height_m) } else { 1.0 };
        let coaxial = if self.effects.coaxial_interference && rotor.lower { self.coaxial_kappa } else { 1.0 };
        let battery =
            if self.effects.battery_sag { 1.0 + self.battery_k_v * (vbat_v - self.battery_v_ref) } else { 1.0 };
        ground * coaxial * battery
    }

    /// The body-frame air-relative velocity: `v_b − R_e^b·w_n` with wind on, else `v_b`.
    pub fn air_velocity_b(&self, state: &State) -> Vec3 {
        if self.effects.wind {
            state.v_b_mps - state.q_nb.to_rotation_matrix().into_inner().tr_mul(&self.wind_n_mps)
        } else {
            state.v_b_mps
        }
    }

    /// Every force and torque term at `state` with the rotors at `rotor_speed_radps`, in the mean
    /// wind (docs/model.md).
    pub fn terms(&self, state: &State, rotor_speed_radps: &[f64; MAX_ROTORS], vbat_v: f64) -> Terms {
        let held = self.step_constants(vbat_v, &Vec3::zeros());
        self.terms_with(state, &state.q_nb.to_rotation_matrix().into_inner(), rotor_speed_radps, &held)
    }

    /// What the terms need that holds still over a step with battery voltage `vbat_v` and the
    /// turbulence gust `gust_n_mps` (see [`StepConstants`]).
    pub(crate) fn step_constants(&self, vbat_v: f64, gust_n_mps: &Vec3) -> StepConstants {
        let e = &self.effects;
        // The thrust factors that do not move with the state (the ground effect does); a
        // switched-off effect contributes an exact 1.0 (`thrust_factor`).
        let battery = if e.battery_sag { 1.0 + self.battery_k_v * (vbat_v - self.battery_v_ref) } else { 1.0 };
        let thrust_scale_ns2 = std::array::from_fn(|i| {
            let rotor = &self.rotors[i];
            let coaxial = if e.coaxial_interference && rotor.lower { self.coaxial_kappa } else { 1.0 };
            rotor.thrust_coefficient * (coaxial * battery)
        });
        let inv_r = 1.0 / self.rotor_radius_m;
        StepConstants {
            thrust_scale_ns2,
            p_sum_b_m: self.rotors().iter().map(|r| r.p_b_m).sum(),
            air_n_mps: self.wind_n_mps + gust_n_mps,
            flapping_a_1c_per_m: inv_r * -self.flapping.a_1c,
            flapping_a_1s_per_m: inv_r * self.flapping.a_1s,
            inverse_motor_time_constant_per_s: 1.0 / self.motor_time_constant_s,
            inverse_mass_per_kg: 1.0 / self.mass_kg,
        }
    }

    /// `terms` with `R_b^e` (`r_nb`) already computed from `state.q_nb`, and what holds still over
    /// the step (the battery voltage, the turbulence gust on top of the mean wind) in `held`.
    ///
    /// This is the inner loop of every flight, written for speed: the rotors two at a time in
    /// two-lane registers, the sums in local accumulators, the terms that are linear in a
    /// per-rotor quantity summed through that quantity (blade flapping, the K terms), and the
    /// cross products written out for forces with zero components (`p × [0, 0, −T]`,
    /// `p × [F_x, F_y, 0]`). It is inlined into the integrator's derivative, so that the terms the
    /// derivative sums never go through memory. The sums are the same as term by term, rotor by
    /// rotor; only the rounding of the regrouped sums differs (relative 1e-16; `physics::tests`
    /// check every term against its per-rotor formula).
    #[inline(always)]
    pub(crate) fn terms_with(
        &self,
        state: &State,
        r_nb: &Mat3,
        rotor_speed_radps: &[f64; MAX_ROTORS],
        held: &StepConstants,
    ) -> Terms {
        let e = &self.effects;
        let w = state.w_b_radps;
        let v_air = if e.wind { state.v_b_mps - r_nb.tr_mul(&held.air_n_mps) } else { state.v_b_mps };
        // v_p: horizontal body-frame velocity, the CG's for every rotor as the paper writes it.
        let v_p = Vec3::new(v_air.x, v_air.y, 0.0);
        let rotors = self.rotors();
        let zero = Vec3::zeros();

        // Blade flapping (eq. 32-33): the force on the body from rotor i is
        // (T_i/ω_i)·(A_flap,i·v_p + B_flap·ω), with A_flap,i = A_0 + s_i·A_1 mirrored with spin and
        // B_flap not. It is linear in T_i/ω_i and in s_i·T_i/ω_i, so the sums over the rotors factor:
        //   Σ f_i = (Σ T_i/ω_i)·(A_0 v_p + B_flap ω) + (Σ s_i T_i/ω_i)·A_1 v_p,
        //   Σ p_i × f_i = (Σ (T_i/ω_i) p_i) × (A_0 v_p + B_flap ω) + (Σ s_i (T_i/ω_i) p_i) × A_1 v_p.
        let f = &self.flapping;
        let (a_1c, a_1s) = (held.flapping_a_1c_per_m, held.flapping_a_1s_per_m);
        let flapping_common =
            Vec3::new(a_1c * v_p.x + (-f.b_2 * w.x + f.b_1 * w.y), a_1c * v_p.y + (f.b_1 * w.x - f.b_2 * w.y), 0.0);
        let flapping_mirrored = Vec3::new(a_1s * v_p.y, -a_1s * v_p.x, 0.0);

        // The rotor pass: thrust (eq. 20, 42-43), its moment (eq. 21), the reaction torque
        // (eq. 23) and Σ s_i ω_i (eq. 27); then, from the pass's T_i/ω_i, the sums blade flapping
        // needs. T_i/ω_i is computed as b_i·ω_i so that a stopped rotor gives 0 (docs/model.md);
        // of the thrust factors only the ground effect moves with the state.
        //
        // The rotors go two at a time, one in each lane of a two-lane register (SSE2, NEON): each
        // sum is kept per lane, and the lanes are added at the end. With an odd rotor count the
        // last pair's second lane holds no rotor: its speed is taken as zero, and it adds exact
        // zeros whatever the state holds past the count.
        let down_b = r_nb.row(2).transpose();
        let zero2 = f64x2::ZERO;
        let (mut thrust_z, mut thrust_tau_x, mut thrust_tau_y, mut reaction_z) = (zero2, zero2, zero2, zero2);
        let mut spin_sum = zero2;
        let pairs = rotors.len().div_ceil(2);
        let mut per_speeds = [zero2; MAX_ROTORS / 2];
        for (pair, per_speed_out) in per_speeds[..pairs].iter_mut().enumerate() {
            let rotor = RotorPair::new(&self.rotors, pair);
            let mut speed = lanes_of(rotor_speed_radps, pair);
            if 2 * pair + 1 == rotors.len() {
                speed = f64x2::new([rotor_speed_radps[2 * pair], 0.0]);
            }
            let mut per_speed = lanes_of(&held.thrust_scale_ns2, pair) * speed;
            if e.ground_effect {
                let height_m =
                    -(f64x2::splat(state.p_n_m.z) + rotor.p_x * down_b.x + rotor.p_y * down_b.y + rotor.p_z * down_b.z);
                per_speed *= ground_effect_factors(self.rotor_radius_m, height_m);
            }
            *per_speed_out = per_speed;
            let thrust = per_speed * speed;
            // f_i = [0, 0, −T_i]; p_i × f_i = [−p_y·T_i, p_x·T_i, 0].
            thrust_z -= thrust;
            thrust_tau_x -= rotor.p_y * thrust;
            thrust_tau_y += rotor.p_x * thrust;
            // eq. 23, consistent form: counter-clockwise rotors (s = −1) push +z.
            reaction_z -= rotor.spin * rotor.torque_coefficient * speed * speed;
            spin_sum += rotor.spin * speed;
        }
        // Blade flapping's sums in a pass of their own: with thrust's in one pass, the
        // accumulators outnumber the registers.
        let (mut per_speed_sum, mut spin_per_speed_sum) = (zero2, zero2);
        let (mut moment_sum, mut spin_moment_sum) = ([zero2; 3], [zero2; 3]);
        if e.blade_flapping {
            for (pair, &per_speed) in per_speeds[..pairs].iter().enumerate() {
                let rotor = RotorPair::new(&self.rotors, pair);
                let spin_per_speed = rotor.spin * per_speed;
                per_speed_sum += per_speed;
                spin_per_speed_sum += spin_per_speed;
                for (k, p_k) in [rotor.p_x, rotor.p_y, rotor.p_z].into_iter().enumerate() {
                    moment_sum[k] += per_speed * p_k;
                    spin_moment_sum[k] += spin_per_speed * p_k;
                }
            }
        }
        let sum = |lanes: f64x2| lanes.reduce_add();
        let (thrust_z, thrust_tau_x, thrust_tau_y, reaction_z) =
            (sum(thrust_z), sum(thrust_tau_x), sum(thrust_tau_y), sum(reaction_z));
        let spin_sum_radps = sum(spin_sum);
        let (per_speed_sum, spin_per_speed_sum) = (sum(per_speed_sum), sum(spin_per_speed_sum));
        let vec = |lanes: [f64x2; 3]| Vec3::new(sum(lanes[0]), sum(lanes[1]), sum(lanes[2]));
        let (moment_sum, spin_moment_sum) = (vec(moment_sum), vec(spin_moment_sum));
        let (flapping_f_b, flapping_tau_b) = if e.blade_flapping {
            (
                per_speed_sum * flapping_common + spin_per_speed_sum * flapping_mirrored,
                cross_horizontal(&moment_sum, &flapping_common)
                    + cross_horizontal(&spin_moment_sum, &flapping_mirrored),
            )
        } else {
            (zero, zero)
        };

        // The K terms (eq. 34-37, 39). With the CG velocity at every rotor (docs/model.md), each is the
        // same horizontal force F = −K·v_p at every rotor, so its sum is n·F and the sum of its
        // moments is (Σ p_i) × F — the fast form of translational drag aside, whose induced
        // velocity follows each rotor's thrust (eq. 36: v_i = √(T_i / (2ρπr²))).
        let rotor_count = rotors.len() as f64;
        let at_every_rotor = |on: bool, k: f64| {
            if on {
                let force = -k * v_p;
                (rotor_count * force, cross_horizontal(&held.p_sum_b_m, &force))
            } else {
                (zero, zero)
            }
        };
        let (rotor_drag_f_b, rotor_drag_tau_b) = at_every_rotor(e.rotor_drag, self.k_rotor_drag);
        let (profile_drag_f_b, profile_drag_tau_b) = at_every_rotor(e.profile_drag, self.k_profile_drag);
        let (translational_drag_f_b, translational_drag_tau_b) = if self.k_translational_2 == 0.0 {
            at_every_rotor(e.translational_drag, self.k_translational_1)
        } else if e.translational_drag {
            let disc = 2.0 * self.air_density_kgpm3 * std::f64::consts::PI * self.rotor_radius_m.powi(2);
            let (mut f_b, mut tau_b) = (zero, zero);
            for (i, rotor) in rotors.iter().enumerate() {
                // T_i, as the rotor pass made it.
                let thrust = per_speeds[i / 2].as_array_ref()[i % 2] * rotor_speed_radps[i];
                let v_induced = (thrust.max(0.0) / disc).sqrt();
                let force = -(self.k_translational_2 * (-v_air.z + v_induced).powi(4)) * v_p;
                f_b += force;
                tau_b += cross_horizontal(&rotor.p_b_m, &force);
            }
            (f_b, tau_b)
        } else {
            (zero, zero)
        };

        // eq. 25-29: L_r = I_r·[0, 0, Σ s_i ω_i]; the body feels −ω × L_r.
        let gyroscopic_tau_b =
            if e.gyroscopic { -w.cross(&Vec3::new(0.0, 0.0, self.rotor_inertia_kgm2 * spin_sum_radps)) } else { zero };
        Terms {
            thrust_f_b: Vec3::new(0.0, 0.0, thrust_z),
            thrust_tau_b: Vec3::new(thrust_tau_x, thrust_tau_y, 0.0),
            reaction_tau_b: Vec3::new(0.0, 0.0, reaction_z),
            gyroscopic_tau_b,
            angular_friction_tau_b: if e.angular_friction {
                -self.angular_friction.component_mul(&signed_square(&w))
            } else {
                zero
            },
            linear_friction_f_b: if e.linear_friction {
                -self.linear_friction.component_mul(&signed_square(&v_air))
            } else {
                zero
            },
            flapping_f_b,
            flapping_tau_b,
            rotor_drag_f_b,
            rotor_drag_tau_b,
            translational_drag_f_b,
            translational_drag_tau_b,
            profile_drag_f_b,
            profile_drag_tau_b,
        }
    }

    /// Angular acceleration (eq. 41): `ω̇ = I⁻¹(τ − ω × Iω − τ_gyro − τ_d − τ_t)`.
    #[inline]
    pub fn angular_acceleration(&self, state: &State, terms: &Terms) -> Vec3 {
        let w = state.w_b_radps;
        self.inertia.inverse() * (terms.torque_b() - w.cross(&(self.inertia.kgm2() * w)))
    }

    /// Body-frame linear acceleration `v̇` (eq. 49, consistent form):
    /// `(f + R_e^b·[0,0,m·g] − f_d − f_t)/m − ω × v`.
    ///
    /// The paper prints the transport term as `+2mω×v`. For a body's own velocity expressed in its
    /// own rotating frame the exact term is `−ω × v`: `v_n = R_b^e·v_b` gives
    /// `v̇_n = R_b^e(v̇_b + ω × v_b)`, so with no force `v̇_b = −ω × v_b`. The factor 2 belongs to a
    /// point moving relative to a rotating frame, not to the frame's own origin
    /// (test `transport_term_keeps_earth_velocity`).
    pub fn linear_acceleration(&self, state: &State, terms: &Terms) -> Vec3 {
        self.linear_acceleration_with(state, &state.q_nb.to_rotation_matrix().into_inner(), terms, 1.0 / self.mass_kg)
    }

    /// `linear_acceleration` with `R_b^e` (`r_nb`) already computed from `state.q_nb`, and 1/m.
    pub(crate) fn linear_acceleration_with(
        &self,
        state: &State,
        r_nb: &Mat3,
        terms: &Terms,
        inverse_mass_per_kg: f64,
    ) -> Vec3 {
        // R_e^b·[0, 0, g] is g times the third row of R_b^e.
        let gravity_b = self.gravity_mps2 * r_nb.row(2).transpose();
        let mut v_dot = terms.force_b() * inverse_mass_per_kg + gravity_b;
        if self.effects.coriolis {
            v_dot -= state.w_b_radps.cross(&state.v_b_mps);
        }
        v_dot
    }

    /// The rotor speed a command leads to, within `[ω_min, ω_max]`.
    pub fn clamp_rotor_speed(&self, speed_radps: f64) -> f64 {
        speed_radps.clamp(self.rotor_min_radps, self.rotor_max_radps)
    }

    /// Moves the CG to `cg_b_m` (from the geometric centre): every rotor position follows.
    pub fn set_cg_offset(&mut self, cg_b_m: Vec3) {
        let shift = self.cg_offset_b_m - cg_b_m;
        let count = self.rotor_count;
        self.rotors[..count].iter_mut().for_each(|r| r.p_b_m += shift);
        self.cg_offset_b_m = cg_b_m;
    }

    /// Rotor speed derivative (first-order lag toward the clamped command).
    pub fn rotor_acceleration(&self, speed_radps: f64, command_radps: f64) -> f64 {
        (self.clamp_rotor_speed(command_radps) - speed_radps) / self.motor_time_constant_s
    }

    /// The accelerometer's specific force in the body frame, m/s²: (non-gravitational force)/m.
    pub fn specific_force_b(&self, state: &State, inputs: &Inputs) -> Vec3 {
        if state.on_ground {
            // The ground's normal force cancels gravity.
            return -state.q_nb.inverse_transform_vector(&Vec3::new(0.0, 0.0, self.gravity_mps2));
        }
        let r_nb = state.q_nb.to_rotation_matrix().into_inner();
        let held = self.step_constants(inputs.vbat_v, &inputs.gust_n_mps);
        self.terms_with(state, &r_nb, &state.rotor_speed_radps, &held).force_b() / self.mass_kg
    }

    /// The shaft power the rotors draw at `rotor_speed_radps`: Σ d_i·ω_i³ (each rotor's reaction
    /// torque times its speed), W. What the battery must supply, before motor and ESC losses.
    pub fn shaft_power_w(&self, rotor_speed_radps: &[f64; MAX_ROTORS]) -> f64 {
        self.rotors().iter().zip(rotor_speed_radps).map(|(r, w)| r.torque_coefficient * w.abs().powi(3)).sum()
    }
}

/// Rotors `2k` and `2k + 1` side by side, one in each lane (the rotor pass of `terms_with`).
struct RotorPair {
    p_x: f64x2,
    p_y: f64x2,
    p_z: f64x2,
    spin: f64x2,
    torque_coefficient: f64x2,
}

impl RotorPair {
    #[inline(always)]
    fn new(rotors: &[Rotor; MAX_ROTORS], pair: usize) -> Self {
        let (a, b) = (&rotors[2 * pair], &rotors[2 * pair + 1]);
        let lanes = |f: fn(&Rotor) -> f64| f64x2::new([f(a), f(b)]);
        RotorPair {
            p_x: lanes(|r| r.p_b_m.x),
            p_y: lanes(|r| r.p_b_m.y),
            p_z: lanes(|r| r.p_b_m.z),
            spin: lanes(|r| r.spin),
            torque_coefficient: lanes(|r| r.torque_coefficient),
        }
    }
}

/// Entries `2k` and `2k + 1` of a per-rotor array, one in each lane.
#[inline(always)]
fn lanes_of(values: &[f64; MAX_ROTORS], pair: usize) -> f64x2 {
    f64x2::new([values[2 * pair], values[2 * pair + 1]])
}

/// `p × f` for a force with no z component: `[−p_z·f_y, p_z·f_x, p_x·f_y − p_y·f_x]`, the same
/// numbers as the full cross product without the products of zeros.
fn cross_horizontal(p: &Vec3, f: &Vec3) -> Vec3 {
    Vec3::new(-(p.z * f.y), p.z * f.x, p.x * f.y - p.y * f.x)
}

/// The most the ground effect multiplies a rotor's thrust by.
const GROUND_EFFECT_CAP: f64 = 1.5;

/// [`ground_effect_factor`] for two rotors at once, one in each lane.
pub(crate) fn ground_effect_factors(rotor_radius_m: f64, rotor_height_m: f64x2) -> f64x2 {
    let cap = f64x2::splat(GROUND_EFFECT_CAP);
    let quarter_radius_m = f64x2::splat(0.25 * rotor_radius_m);
    // 1/(1 − (r/(4z))²) written as z²/(z² − (r/4)²): one division instead of two. (`min` takes
    // the other lane where one is NaN, as `f64::min` does.)
    let height_sq = rotor_height_m * rotor_height_m;
    let factor = (height_sq / (height_sq - quarter_radius_m * quarter_radius_m)).min(cap);
    rotor_height_m.cmp_le(quarter_radius_m).blend(cap, factor)
}

/// Ground-effect thrust gain `min(1/(1 − (r/(4·z_r))²), 1.5)`, 1.5 where undefined (z_r ≤ r/4)
/// (Cheeseman & Bennett 1955): [`ground_effect_factors`] for one rotor.
pub fn ground_effect_factor(rotor_radius_m: f64, rotor_height_m: f64) -> f64 {
    ground_effect_factors(rotor_radius_m, f64x2::splat(rotor_height_m)).as_array_ref()[0]
}
