//! Wind: a steady component plus Dryden turbulence in the low-altitude form of MIL-F-8785C
//! (also MIL-HDBK-1797's), drawn at the slot rate and held over the slot (issue 27).
//!
//! ```text
//! h in ft (10 ≤ h ≤ 1000):  L_w = h,  L_u = L_v = h / (0.177 + 0.000823 h)^1.2
//!                           σ_w = 0.1 W₂₀,  σ_u = σ_v = σ_w / (0.177 + 0.000823 h)^0.4
//! R_u(τ) = σ_u² e^{−Vτ/L_u}                    H_u(s) ∝ 1 / (1 + (L_u/V) s)
//! R_v(τ) = σ_v² (1 − Vτ/(2L_v)) e^{−Vτ/L_v}     H_v(s) ∝ (1 + √3 (L_v/V) s) / (1 + (L_v/V) s)²
//! ```
//!
//! u blows along s_x, v along s_y and w vertically. Each component is its shaping filter's
//! state, discretised exactly over a slot and started in its stationary law, so the gust is
//! stationary from the first slot and its covariance is the closed form at every lag. The
//! formation's spacing (2.5 m) is far below the scale lengths (`L_u` ≈ 67 m at 10 m), so
//! leader and follower fly through the same gust.

use super::params::PlantParams;
use nalgebra::{Matrix2, Vector2, Vector3};
use rand_distr::{Distribution, StandardNormal};
use rand_xoshiro::Xoshiro256PlusPlus;

/// Metres per foot.
const FOOT: f64 = 0.3048;
/// MIL-F-8785C's low-altitude form holds from 10 ft up to 1000 ft; below 10 ft it takes
/// 10 ft.
const LOWEST_FT: f64 = 10.0;
/// The least airspeed Dryden's frozen-turbulence time scales `L/V` are formed with: a
/// vehicle slower than this (hovering) sees the gust evolve as at 1 m/s.
pub const LEAST_AIRSPEED: f64 = 1.0;

/// Dryden's intensities `[σ_u, σ_v, σ_w]` and scale lengths `[L_u, L_v, L_w]` in SI units at
/// height `altitude` (m) with `W₂₀ = turbulence` (m/s).
pub fn dryden_scales(altitude: f64, turbulence: f64) -> ([f64; 3], [f64; 3]) {
    let h = (altitude / FOOT).max(LOWEST_FT);
    let base = 0.177 + 0.000823 * h;
    let sigma_w = 0.1 * turbulence;
    let sigma_u = sigma_w / base.powf(0.4);
    let length_u = h / base.powf(1.2) * FOOT;
    ([sigma_u, sigma_u, sigma_w], [length_u, length_u, h * FOOT])
}

/// One lateral-type (second-order) component, exactly discretised: `x ← Φx + Lξ`, gust
/// `c·x`, stationary covariance `P`.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Lateral {
    transition: Matrix2<f64>,
    noise_root: Matrix2<f64>,
    stationary_root: Matrix2<f64>,
    output: Vector2<f64>,
}

impl Lateral {
    /// The component of intensity `sigma` and time scale `T = L/V` over a slot `dt`, in the
    /// controllable form of `(1 + √3 T s)/(1 + T s)²` driven by white noise of intensity
    /// `σ² T`: its stationary variance is then `σ²`.
    fn new(sigma: f64, scale: f64, dt: f64) -> Self {
        let t = scale;
        let a = Matrix2::new(0.0, 1.0, -1.0 / (t * t), -2.0 / t);
        // Stationary covariance of the unit-intensity filter: diag(T³/4, T/4).
        let p = Matrix2::new(t.powi(3) / 4.0, 0.0, 0.0, t / 4.0) * (sigma * sigma * t);
        // A + I/T is nilpotent (a double pole at −1/T), so e^{A dt} = e^{−dt/T}(I + (A + I/T) dt).
        let transition =
            (Matrix2::identity() + (a + Matrix2::identity() / t) * dt) * (-dt / t).exp();
        let q = p - transition * p * transition.transpose();
        Self {
            transition,
            noise_root: cholesky2(&q),
            stationary_root: cholesky2(&p),
            output: Vector2::new(1.0 / (t * t), 3f64.sqrt() / t),
        }
    }
}

/// The lower Cholesky factor of a symmetric 2×2 matrix that is positive semidefinite up to
/// rounding (a negative pivot from rounding is taken as 0).
fn cholesky2(m: &Matrix2<f64>) -> Matrix2<f64> {
    let l11 = m[(0, 0)].max(0.0).sqrt();
    let l21 = if l11 > 0.0 { m[(1, 0)] / l11 } else { 0.0 };
    let l22 = (m[(1, 1)] - l21 * l21).max(0.0).sqrt();
    Matrix2::new(l11, 0.0, l21, l22)
}

/// The wind model of a realization: the steady wind and, in turbulence, Dryden's filters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Wind {
    steady: Vector3<f64>,
    turbulence: Option<Dryden>,
}

#[derive(Debug, Clone, Copy, PartialEq)]
struct Dryden {
    /// u: `x ← a x + σ√(1 − a²) ξ`.
    decay: f64,
    sigma_u: f64,
    lateral: Lateral,
    vertical: Lateral,
}

/// The gust filters' states.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Gust {
    u: f64,
    v: Vector2<f64>,
    w: Vector2<f64>,
}

impl Wind {
    /// The wind of `params` for a vehicle cruising at `cruise_speed` with slots of `dt` s:
    /// the time scales are `L/V` with `V` the nominal airspeed, at least [`LEAST_AIRSPEED`].
    pub fn new(params: &PlantParams, cruise_speed: f64, dt: f64) -> Self {
        let steady = Vector3::new(params.wind_x, params.wind_y, 0.0);
        let airspeed = Vector3::new(cruise_speed - params.wind_x, -params.wind_y, 0.0)
            .norm()
            .max(LEAST_AIRSPEED);
        let turbulence = (params.turbulence > 0.0).then(|| {
            let (sigma, length) = dryden_scales(params.altitude, params.turbulence);
            let scale = length.map(|l| l / airspeed);
            Dryden {
                decay: (-dt / scale[0]).exp(),
                sigma_u: sigma[0],
                lateral: Lateral::new(sigma[1], scale[1], dt),
                vertical: Lateral::new(sigma[2], scale[2], dt),
            }
        });
        Self { steady, turbulence }
    }

    /// Whether the air is turbulent: only then does the wind draw random numbers.
    pub fn is_turbulent(&self) -> bool {
        self.turbulence.is_some()
    }

    /// A gust drawn from the filters' stationary law (none in calm air: no draw).
    pub fn start(&self, rng: &mut Xoshiro256PlusPlus) -> Gust {
        let Some(d) = &self.turbulence else {
            return Gust::default();
        };
        let mut normal = || -> f64 { StandardNormal.sample(rng) };
        let u = d.sigma_u * normal();
        let v = d.lateral.stationary_root * Vector2::new(normal(), normal());
        let w = d.vertical.stationary_root * Vector2::new(normal(), normal());
        Gust { u, v, w }
    }

    /// The gust one slot later (five normals; none without turbulence).
    pub fn step(&self, gust: &mut Gust, rng: &mut Xoshiro256PlusPlus) {
        let Some(d) = &self.turbulence else {
            return;
        };
        let mut normal = || -> f64 { StandardNormal.sample(rng) };
        gust.u = d.decay * gust.u + d.sigma_u * (1.0 - d.decay * d.decay).sqrt() * normal();
        gust.v =
            d.lateral.transition * gust.v + d.lateral.noise_root * Vector2::new(normal(), normal());
        gust.w = d.vertical.transition * gust.w
            + d.vertical.noise_root * Vector2::new(normal(), normal());
    }

    /// The air's velocity in the world frame: steady wind plus the gust.
    pub fn velocity(&self, gust: &Gust) -> Vector3<f64> {
        match &self.turbulence {
            None => self.steady,
            Some(d) => {
                self.steady
                    + Vector3::new(
                        gust.u,
                        d.lateral.output.dot(&gust.v),
                        d.vertical.output.dot(&gust.w),
                    )
            }
        }
    }
}
