//! The analysed part of a log: airborne samples in contiguous segments, the model states they
//! describe, and the smoothing kernels of the torque channel.
//!
//! The torque channel needs `ω̇`, which no sensor gives. It comes from a local least-squares slope
//! of the gyro over a window `±T` (a Savitzky-Golay derivative written for uneven sample times).
//! That slope equals the true `ω̇` smoothed by the parabolic kernel `h(τ) = 1 − (τ/T)²`
//! (integration by parts: `−∫h'·ω = ∫h·ω̇`, as `h(±T) = 0`). So the model side of the torque
//! equation is smoothed by the same kernel, and the equation stays exact at every frequency
//! instead of losing the fast part of the angular acceleration to the derivative filter.

use crate::flightlog::Sample;
use crate::math::Vec3;
use crate::physics::{Model, State};
use crate::replay::{state_from_sample, NOMINAL_VBAT_V};

/// Half-width of the smoothing window, s (at least three sample intervals).
pub const KERNEL_HALF_WIDTH_S: f64 = 0.04;
/// A sample counts as airborne when its CG is this far above the landing-gear height, m.
pub const AIRBORNE_MARGIN_M: f64 = 0.03;
/// Airborne time dropped at both ends of every segment (lift-off and touch-down transients), s.
pub const SEGMENT_TRIM_S: f64 = 0.25;
/// Half-width of the local quadratic fit that smooths the logged position, s. Only the height
/// matters to the model (ground effect), and its regressor is steep near the ground: 1 cm of GPS
/// noise there biases the fitted gain by 5-7 % unsmoothed, < 1 % smoothed (errors in variables).
pub const POSITION_SMOOTHING_S: f64 = 0.1;
/// Shortest segment worth analysing, s.
pub const MIN_SEGMENT_S: f64 = 1.0;

/// One analysed instant: a point with a full smoothing window around it.
#[derive(Debug, Clone)]
pub struct Row {
    /// Index of the centre point.
    pub pt: usize,
    /// First point of the window.
    pub lo: usize,
    /// Smoothing weights (sum 1) over points `lo..lo + weights.len()`.
    pub smooth: Vec<f64>,
    /// Slope weights (exact for straight lines): `Σ slope·x` is the smoothed derivative of `x`.
    pub slope: Vec<f64>,
    /// Measured angular acceleration (smoothed gyro derivative), body frame, rad/s².
    pub w_dot_meas_b_radps2: Vec3,
}

/// The analysed log.
#[derive(Debug, Clone)]
pub struct Data {
    /// Airborne samples in contiguous segments, in time order ("points").
    pub samples: Vec<Sample>,
    /// The state each point describes (for the nominal model's geometry).
    pub states: Vec<State>,
    /// Battery voltage of each point, V (the nominal value when the log has none).
    pub vbat_v: Vec<f64>,
    /// The analysed instants, in time order.
    pub rows: Vec<Row>,
    /// Whether the log has a `vbat_v` column on every sample, and rotor commands.
    pub has_vbat: bool,
    pub has_commands: bool,
    /// Samples in the log, and how many of them are airborne points.
    pub log_samples: usize,
    /// Median sample interval, s.
    pub dt_median_s: f64,
    /// Index of the segment of every point.
    pub segment: Vec<usize>,
}

impl Data {
    /// The time of row `k`, s.
    pub fn t(&self, row: usize) -> f64 {
        self.samples[self.rows[row].pt].t_s
    }

    /// Analysed duration (sum over segments of the rows' time span), s.
    pub fn analysed_s(&self) -> f64 {
        let mut total = 0.0;
        let mut start = 0;
        for k in 1..=self.rows.len() {
            let split = k == self.rows.len() || self.segment[self.rows[k].pt] != self.segment[self.rows[k - 1].pt];
            if split {
                total += self.t(k - 1) - self.t(start);
                start = k;
            }
        }
        total
    }
}

/// Cuts the log into airborne segments and builds the kernels.
pub fn prepare(model: &Model, log: &[Sample]) -> Data {
    let mut dts: Vec<f64> = log.windows(2).map(|w| w[1].t_s - w[0].t_s).collect();
    dts.sort_by(f64::total_cmp);
    let dt_median_s = dts.get(dts.len() / 2).copied().unwrap_or(0.0);
    let gap_s = (5.0 * dt_median_s).max(0.05);
    let airborne = |s: &Sample| -s.p_n_m.z > model.gear_height_m + AIRBORNE_MARGIN_M;

    // Contiguous airborne runs without time gaps.
    let mut runs: Vec<(usize, usize)> = Vec::new();
    let mut start: Option<usize> = None;
    for k in 0..log.len() {
        let continues = k > 0 && log[k].t_s - log[k - 1].t_s <= gap_s;
        if !airborne(&log[k]) || (start.is_some() && !continues) {
            if let Some(s) = start.take() {
                runs.push((s, k));
            }
        }
        if airborne(&log[k]) && start.is_none() {
            start = Some(k);
        }
    }
    if let Some(s) = start {
        runs.push((s, log.len()));
    }

    let has_vbat = log.iter().all(|s| s.vbat_v.is_some());
    let has_commands = log.iter().all(|s| s.rotor_cmd_radps.is_some());
    let mut data = Data {
        samples: Vec::new(),
        states: Vec::new(),
        vbat_v: Vec::new(),
        rows: Vec::new(),
        has_vbat,
        has_commands,
        log_samples: log.len(),
        dt_median_s,
        segment: Vec::new(),
    };
    let half_s = KERNEL_HALF_WIDTH_S.max(3.0 * dt_median_s);
    for (seg, &(a, b)) in runs.iter().enumerate() {
        let (t0, t1) = (log[a].t_s + SEGMENT_TRIM_S, log[b - 1].t_s - SEGMENT_TRIM_S);
        if t1 - t0 < MIN_SEGMENT_S {
            continue;
        }
        let first = data.samples.len();
        for s in &log[a..b] {
            if s.t_s < t0 || s.t_s > t1 {
                continue;
            }
            let mut state = state_from_sample(model, s);
            state.on_ground = false;
            data.states.push(state);
            data.vbat_v.push(s.vbat_v.unwrap_or(NOMINAL_VBAT_V));
            data.samples.push(s.clone());
            data.segment.push(seg);
        }
        let last = data.samples.len();
        let times: Vec<f64> = data.samples[first..last].iter().map(|s| s.t_s).collect();
        let positions: Vec<Vec3> = data.states[first..last].iter().map(|s| s.p_n_m).collect();
        for (k, state) in data.states[first..last].iter_mut().enumerate() {
            state.p_n_m = local_quadratic(&times, &positions, k, POSITION_SMOOTHING_S);
        }
        let mut lo = 0;
        let mut hi = 0;
        for (k, &tk) in times.iter().enumerate() {
            if tk - times[0] < half_s || times[times.len() - 1] - tk < half_s {
                continue;
            }
            while times[lo] < tk - half_s {
                lo += 1;
            }
            while hi + 1 < times.len() && times[hi + 1] <= tk + half_s {
                hi += 1;
            }
            // One sample beyond the window on each side for the cubic integration rule.
            if lo == 0 || hi + 1 >= times.len() {
                continue;
            }
            let gyro: Vec<Vec3> = data.samples[first + lo - 1..=first + hi + 1].iter().map(|s| s.w_b_radps).collect();
            if let Some((smooth, slope)) = kernel(&times[lo - 1..=hi + 1], tk, half_s) {
                let w_dot = slope.iter().zip(&gyro).fold(Vec3::zeros(), |acc, (c, w)| acc + w * *c);
                data.rows.push(Row { pt: first + k, lo: first + lo - 1, smooth, slope, w_dot_meas_b_radps2: w_dot });
            }
        }
    }
    data
}

/// The value at `times[k]` of a least-squares quadratic through the samples within `±half_s`.
fn local_quadratic(times: &[f64], values: &[Vec3], k: usize, half_s: f64) -> Vec3 {
    let t0 = times[k];
    let lo = times.partition_point(|t| *t < t0 - half_s);
    let hi = times.partition_point(|t| *t <= t0 + half_s);
    let mut a = nalgebra::Matrix3::<f64>::zeros();
    let mut b = nalgebra::Matrix3::<f64>::zeros();
    for j in lo..hi {
        let u = (times[j] - t0) / half_s;
        let basis = nalgebra::Vector3::new(1.0, u, u * u);
        a += basis * basis.transpose();
        b += basis * values[j].transpose();
    }
    match a.try_inverse() {
        Some(inv) => (inv * b).row(0).transpose(),
        None => values[k],
    }
}

/// Parabolic smoothing weights around `t0` and the matching slope weights (see the module notes),
/// for uneven sample times. `times` holds the window plus one sample beyond it on each side (the
/// slope weights are zero there).
fn kernel(times: &[f64], t0: f64, half_s: f64) -> Option<(Vec<f64>, Vec<f64>)> {
    let n = times.len();
    if n < 7 {
        return None;
    }
    let inner = 1..n - 1;
    let width = |k: usize| 0.5 * (times[k + 1] - times[k - 1]);
    let h = |k: usize| (1.0 - ((times[k] - t0) / half_s).powi(2)).max(0.0);
    let total: f64 = inner.clone().map(|k| h(k) * width(k)).sum();
    if total <= 0.0 {
        return None;
    }
    // Slope weights: −h'(τ) = 2τ/T², made exact for constants and straight lines.
    let mut slope = vec![0.0; n];
    for k in inner.clone() {
        slope[k] = 2.0 * (times[k] - t0) / (half_s * half_s) * width(k) / total;
    }
    let mean = slope.iter().sum::<f64>() / (n - 2) as f64;
    inner.clone().for_each(|k| slope[k] -= mean);
    let gain: f64 = slope.iter().zip(times).map(|(c, t)| c * (t - t0)).sum();
    if gain.abs() < 1e-12 {
        return None;
    }
    slope.iter_mut().for_each(|c| *c /= gain);
    // Smoothing weights from the slope weights by summation by parts,
    // Σ slope·x = −Σ_k C_k·(x_{k+1} − x_k) with C_k = Σ_{j≤k} slope_j, and each increment the
    // integral of ẋ over its interval by the cubic through the four nearest samples. So
    // Σ slope·x = Σ smooth·ẋ holds for the samples themselves to fourth order in the interval,
    // not only for the continuous kernels.
    let mut cumulative = 0.0;
    let mut smooth = vec![0.0; n];
    for k in 0..n - 1 {
        cumulative += slope[k];
        if cumulative == 0.0 {
            continue;
        }
        if k >= 1 && k + 2 < n {
            for (j, w) in cubic_interval_weights(&times[k - 1..=k + 2]).iter().enumerate() {
                smooth[k - 1 + j] -= cumulative * w;
            }
        } else {
            let share = 0.5 * (times[k + 1] - times[k]);
            smooth[k] -= cumulative * share;
            smooth[k + 1] -= cumulative * share;
        }
    }
    Some((smooth, slope))
}

/// Weights of the four samples at `t` in `∫_{t[1]}^{t[2]} f` for the cubic through them
/// (two-point Gauss-Legendre on the Lagrange basis, exact for cubics).
fn cubic_interval_weights(t: &[f64]) -> [f64; 4] {
    let (a, b) = (t[1], t[2]);
    let half = 0.5 * (b - a);
    let mid = 0.5 * (a + b);
    let nodes = [mid - half / 3f64.sqrt(), mid + half / 3f64.sqrt()];
    std::array::from_fn(|j| {
        nodes
            .iter()
            .map(|&s| (0..4).filter(|&m| m != j).map(|m| (s - t[m]) / (t[j] - t[m])).product::<f64>())
            .sum::<f64>()
            * half
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn slope_of_a_cubic_matches_the_smoothed_derivative_on_uneven_times() {
        // ω(t) = t³: ω̇ smoothed by h over ±T around t0 is 3·t0² + 3·T²/5 (∫τ²h / ∫h = T²/5).
        let t0 = 1.0;
        let half = 0.05;
        // 200 Hz with ±10 % jitter, t0 on a sample.
        let times: Vec<f64> = (-11..=11)
            .map(|k: i32| t0 + 0.005 * k as f64 + if k % 2 == 0 { 0.0 } else { 0.0005 * (k % 3) as f64 })
            .collect();
        let values: Vec<Vec3> = times.iter().map(|t| Vec3::new(t * t * t, 2.0 * t, 0.0)).collect();
        let (smooth, slope) = kernel(&times, t0, half).unwrap();
        let w_dot = slope.iter().zip(&values).fold(Vec3::zeros(), |acc, (c, v)| acc + v * *c);
        assert!((smooth.iter().sum::<f64>() - 1.0).abs() < 1e-12);
        let expected = 3.0 * t0 * t0 + 3.0 * half * half / 5.0;
        assert!((w_dot.x - expected).abs() < 2e-3 * expected, "{} vs {expected}", w_dot.x);
        assert!((w_dot.y - 2.0).abs() < 1e-9);
        // The smoothing of the derivative 3t² by the same weights agrees.
        let smoothed: f64 = smooth.iter().zip(&times).map(|(w, t)| w * 3.0 * t * t).sum();
        assert!((smoothed - w_dot.x).abs() < 1e-12 * expected, "{smoothed} vs {}", w_dot.x);
    }
}
