//! The rigid-body quadrotor (issue 27) against independent truths: the paper's linear model
//! as its Jacobian at hover and in cruise, closed-form rotations, RK4's order, the
//! quaternion's norm, Dryden's covariance, and the linear closed loop at small signals.

use eventmimo::airframe::mixer::Mixer;
use eventmimo::airframe::rigid_body::{Airframe, BodyState, OutOfPlane, at, embed, paper_state};
use eventmimo::airframe::wind::{Wind, dryden_scales};
use eventmimo::airframe::{PlantKind, PlantParams, PlantStep, RigidBodyPair};
use eventmimo::plant::{InputVector, STATE_DIM, StateMatrix, StateVector, uav_continuous};
use eventmimo::scenario::Scenario;
use eventmimo::simulation::{Scheme, SimConfig, simulate};
use eventmimo::streams::{RealizationSeed, Streams};
use nalgebra::{SMatrix, UnitQuaternion, Vector3};
use rand::SeedableRng;
use rand_xoshiro::Xoshiro256PlusPlus;

const G: f64 = 9.81;

/// The airframe without motor lag and drag: the setting of the paper's linearisation.
fn ideal() -> PlantParams {
    PlantParams {
        motor_time_constant: 0.0,
        drag_coefficient: 0.0,
        ..PlantParams::default()
    }
}

/// The time derivative of the paper's 8 states read off the rigid body at `x`, with the
/// rotor commands of `u` and the holds held: a central difference of the read-off along the
/// flow, over RK4 steps of ±`h` (short enough that RK4 is exact to rounding).
fn paper_rate(params: &PlantParams, x: &BodyState, u: &InputVector, cruise: f64) -> StateVector {
    let airframe = Airframe::new(params, G);
    let mixer = Mixer::new(params, G);
    let (angles, rates) = eventmimo::airframe::rigid_body::euler(x);
    let rest = OutOfPlane {
        height: x[at::POSITION + 2],
        climb: x[at::VELOCITY + 2],
        yaw: angles[2],
        yaw_rate: rates[2],
    };
    let command = mixer.command(u, angles[0].cos() * angles[1].cos(), &rest);
    let mut held = *x;
    for (i, n) in command.speeds.iter().enumerate() {
        held[at::ROTORS + i] = *n;
    }
    let h = 1e-4;
    let calm = Vector3::zeros();
    let ahead = airframe.rk4_step(&held, &command.speeds, &calm, h);
    let behind = airframe.rk4_step(&held, &command.speeds, &calm, -h);
    (paper_state(&ahead, h, cruise) - paper_state(&behind, -h, cruise)) / (2.0 * h)
}

/// The Jacobians `∂ṡ/∂s` and `∂ṡ/∂u` of the read-off 8 states at the operating point
/// `(s₀, u = 0)`, by central differences of step `d`.
fn jacobians(
    params: &PlantParams,
    s0: &StateVector,
    cruise: f64,
) -> (StateMatrix, SMatrix<f64, STATE_DIM, 2>) {
    let hover = [params.hover_speed(G); 4];
    let body = |s: &StateVector| embed(s, &OutOfPlane::default(), 0.0, cruise, &hover, 0.0);
    let zero = InputVector::zeros();
    let d = 1e-5;
    let mut a = StateMatrix::zeros();
    for j in 0..STATE_DIM {
        let mut plus = *s0;
        let mut minus = *s0;
        plus[j] += d;
        minus[j] -= d;
        let column = (paper_rate(params, &body(&plus), &zero, cruise)
            - paper_rate(params, &body(&minus), &zero, cruise))
            / (2.0 * d);
        a.set_column(j, &column);
    }
    let mut b = SMatrix::<f64, STATE_DIM, 2>::zeros();
    for j in 0..2 {
        let mut plus = InputVector::zeros();
        let mut minus = InputVector::zeros();
        plus[j] += d;
        minus[j] -= d;
        let column = (paper_rate(params, &body(s0), &plus, cruise)
            - paper_rate(params, &body(s0), &minus, cruise))
            / (2.0 * d);
        b.set_column(j, &column);
    }
    (a, b)
}

/// At hover, with altitude and yaw hold, no drag and no motor lag, the rigid body's Jacobian
/// on the paper's 8 states is Ã and B̃ of Sec. II-D.
#[test]
fn linearisation_at_hover_is_the_papers_model() {
    let (a, b) = jacobians(&ideal(), &StateVector::zeros(), 0.0);
    let (a_paper, b_paper) = uav_continuous(G);
    // Central differences of step 1e-5 over RK4 steps of 1e-4: truncation ~1e-9, rounding
    // ~1e-16/(1e-5·1e-4) = 1e-7 on entries of size g.
    assert!((a - a_paper).abs().max() < 1e-6, "A:{a}");
    assert!((b - b_paper).abs().max() < 1e-6, "B:{b}");
}

/// In steady cruise at v_c with quadratic drag, the trim pitch `tan ϑ₀ = c_D v_c²/(m g)`
/// holds the speed, and the Jacobian is Ã with the drag's analytic derivatives
/// `∂(−c_D‖v‖v/m)/∂v = −(c_D v_c/m)(I + e_x e_xᵀ)` and the tilt gains `g/cos²ϑ₀` (along s_x)
/// and `g/cos ϑ₀` (along s_y).
#[test]
fn linearisation_in_cruise_adds_the_drag_derivatives() {
    let params = PlantParams {
        motor_time_constant: 0.0,
        ..PlantParams::default()
    };
    let cruise = 6.0;
    let c = params.drag_coefficient / params.mass;
    let trim = (c * cruise * cruise / G).atan();
    let mut s0 = StateVector::zeros();
    s0[2] = trim;
    // The trim is an equilibrium: the read-off rates vanish.
    let hover = [params.hover_speed(G); 4];
    let x0 = embed(&s0, &OutOfPlane::default(), 0.0, cruise, &hover, 0.0);
    let rate = paper_rate(&params, &x0, &InputVector::zeros(), cruise);
    assert!(rate.abs().max() < 1e-7, "trim is not steady: {rate}");
    let (a, b) = jacobians(&params, &s0, cruise);
    let (mut a_expected, b_expected) = uav_continuous(G);
    a_expected[(1, 1)] = -2.0 * c * cruise;
    a_expected[(1, 2)] = G / trim.cos().powi(2);
    a_expected[(5, 5)] = -c * cruise;
    a_expected[(5, 6)] = G / trim.cos();
    assert!(
        (a - a_expected).abs().max() < 1e-6,
        "A:{a}\nexpected{a_expected}"
    );
    assert!((b - b_expected).abs().max() < 1e-6, "B:{b}");
}

/// Hover is an exact equilibrium: over 10⁴ slots with no input, noise or wind the paper's 8
/// states stay exactly zero (the four rotors share one speed, so no torque and no horizontal
/// force arise) and the height stays within rounding of the reference.
#[test]
fn hover_is_an_exact_equilibrium() {
    let params = PlantParams::default();
    let scenario = Scenario {
        cruise_speed: 0.0,
        ..Scenario::default()
    };
    let zero = StateVector::zeros();
    let streams = Streams::new(RealizationSeed::from(1));
    let mut pair = RigidBodyPair::new(&params, G, &scenario, 0.1, &zero, &zero, &streams);
    let (mut leader, mut follower) = (zero, zero);
    let u = InputVector::zeros();
    for slot in 0..10_000 {
        pair.step(slot, &mut leader, &u, &zero, &mut follower, &u, &zero);
        assert_eq!(leader, zero, "slot {slot}");
        assert_eq!(follower, zero, "slot {slot}");
    }
    let body = pair.follower();
    assert!(
        body[at::POSITION + 2].abs() < 1e-12,
        "height {}",
        body[at::POSITION + 2]
    );
    let metrics = pair.metrics(10_000).unwrap();
    assert_eq!(metrics.saturated_slots, 0);
    assert!(!metrics.crashed);
    // Hover power: four rotors at n_h, Σ k_m n_h³ / η, for 1000 s.
    let n = params.hover_speed(G);
    let expected = 4.0 * params.torque_coefficient * n.powi(3) / params.motor_efficiency * 1000.0;
    assert!((metrics.propulsion_energy / expected - 1.0).abs() < 1e-9);
}

/// A constant torque about a principal axis from rest turns the body about that axis by
/// `½ (τ/J) t²` (the gyroscopic term vanishes with Ω parallel to a principal axis).
#[test]
fn constant_torque_from_rest_gives_the_known_rotation() {
    let params = ideal();
    let airframe = Airframe::new(&params, G);
    let n_h = params.hover_speed(G);
    // n₁² − n₂² = d: τ_y = l k_f d about the pitch axis; then n₄² − n₃² = d about roll.
    let d = 1e5;
    for (command, axis, inertia) in [
        (
            [
                (n_h * n_h + d / 2.0).sqrt(),
                (n_h * n_h - d / 2.0).sqrt(),
                n_h,
                n_h,
            ],
            Vector3::y_axis(),
            params.inertia[1],
        ),
        (
            [
                n_h,
                n_h,
                (n_h * n_h - d / 2.0).sqrt(),
                (n_h * n_h + d / 2.0).sqrt(),
            ],
            Vector3::x_axis(),
            params.inertia[0],
        ),
    ] {
        let mut x = embed(
            &StateVector::zeros(),
            &OutOfPlane::default(),
            0.0,
            0.0,
            &command,
            0.0,
        );
        let t = 0.3;
        airframe.integrate(&mut x, &command, &Vector3::zeros(), t, 300);
        let alpha = params.arm * params.thrust_coefficient * d / inertia;
        let expected = UnitQuaternion::from_axis_angle(&axis, 0.5 * alpha * t * t);
        let got = eventmimo::airframe::rigid_body::attitude(&x);
        assert!(
            got.angle_to(&expected) < 1e-10,
            "{} rad off",
            got.angle_to(&expected)
        );
        let rates = Vector3::new(x[at::RATES], x[at::RATES + 1], x[at::RATES + 2]);
        assert!((rates - axis.into_inner() * alpha * t).norm() < 1e-10);
    }
}

/// Torque-free spin of an axisymmetric body (J_x = J_y): the transverse rate precesses at
/// `λ = (J_z − J_x) Ω_z / J_x`, `p = ω₀ cos λt`, `q = ω₀ sin λt` (Euler's equations): the
/// gyroscopic term `Ω × JΩ` at work.
#[test]
fn torque_free_spin_precesses_at_the_closed_form_rate() {
    let params = ideal();
    let airframe = Airframe::new(&params, G);
    let [jx, _, jz] = params.inertia;
    let (w0, spin) = (0.5, 20.0);
    let mut x = BodyState::zeros();
    x[at::QUATERNION] = 1.0;
    x[at::RATES] = w0;
    x[at::RATES + 2] = spin;
    let t = 1.0;
    // All rotors stopped: no thrust, no torque.
    airframe.integrate(&mut x, &[0.0; 4], &Vector3::zeros(), t, 2000);
    let lambda = (jz - jx) * spin / jx;
    assert!((x[at::RATES] - w0 * (lambda * t).cos()).abs() < 1e-9);
    assert!((x[at::RATES + 1] - w0 * (lambda * t).sin()).abs() < 1e-9);
    assert!((x[at::RATES + 2] - spin).abs() < 1e-12);
}

/// RK4's global error falls as h⁴: halving the step divides the error at a fixed time by
/// about 16, on a flight with motor lag, drag, wind and a tilted, spinning start.
#[test]
fn rk4_global_error_falls_as_the_fourth_power_of_the_step() {
    let params = PlantParams {
        drag_coefficient: 0.05,
        ..PlantParams::default()
    };
    let airframe = Airframe::new(&params, G);
    let n_h = params.hover_speed(G);
    let mut s = StateVector::zeros();
    s[2] = 0.3;
    s[3] = 1.0;
    s[6] = -0.2;
    s[7] = 2.0;
    let rest = OutOfPlane {
        yaw_rate: 0.5,
        ..OutOfPlane::default()
    };
    let start = embed(
        &s,
        &rest,
        0.0,
        3.0,
        &[n_h * 0.9, n_h * 1.1, n_h, n_h * 0.95],
        0.0,
    );
    let command = [n_h * 1.2, n_h * 0.8, n_h * 1.05, n_h];
    let wind = Vector3::new(-2.0, 1.0, 0.3);
    let at_time = |steps: u32| {
        let mut x = start;
        airframe.integrate(&mut x, &command, &wind, 0.5, steps);
        x
    };
    let reference = at_time(6400);
    let errors: Vec<f64> = [25, 50, 100, 200]
        .iter()
        .map(|&n| (at_time(n) - reference).abs().max())
        .collect();
    for pair in errors.windows(2) {
        let ratio = pair[0] / pair[1];
        // 2⁴ = 16, within the next order's share at these steps.
        assert!((12.0..20.0).contains(&ratio), "errors {errors:?}");
    }
}

/// The quaternion stays of unit norm to 1e-12 over 10⁴ slots of a swerving, gusty flight.
#[test]
fn quaternion_stays_unit_norm() {
    let params = PlantParams {
        turbulence: 7.7,
        ..PlantParams::default()
    };
    let config = SimConfig::paper(10.0).with_plant(params).unwrap();
    let streams = Streams::new(RealizationSeed::from(4));
    // One slow 8 m swerve over the 1000 s, in light turbulence.
    let scenario = Scenario {
        swerve_offset: 8.0,
        swerve_end: 990.0,
        ..config.scenario
    };
    let leader0 = scenario.leader_initial();
    let follower0 = leader0;
    let mut pair = RigidBodyPair::new(&params, G, &scenario, 0.1, &leader0, &follower0, &streams);
    let (mut leader, mut follower) = (leader0, follower0);
    let gain = config.model.gain;
    for slot in 0..10_000u64 {
        let t = slot as f64 * 0.1;
        let reference = scenario.leader_reference(t, G);
        let u = -gain * (leader - reference);
        let v = -gain * (follower - reference);
        let zero = StateVector::zeros();
        pair.step(slot, &mut leader, &u, &zero, &mut follower, &v, &zero);
        for body in [pair.leader(), pair.follower()] {
            let norm = body.fixed_rows::<4>(at::QUATERNION).norm();
            assert!((norm - 1.0).abs() < 1e-12, "slot {slot}: |q| = {norm}");
        }
        assert!(!pair.crashed(), "slot {slot}");
    }
}

/// Dryden's gust components have the closed-form variance and autocorrelation of
/// MIL-F-8785C, `σ_u² e^{−Vτ/L_u}` and `σ_v² (1 − Vτ/(2L_v)) e^{−Vτ/L_v}`, within Monte Carlo
/// error over independent stationary chains.
#[test]
fn dryden_gusts_have_the_closed_form_covariance() {
    let params = PlantParams {
        turbulence: 15.4,
        altitude: 20.0,
        wind_x: 1.0,
        ..PlantParams::default()
    };
    let (cruise, dt) = (6.0, 0.1);
    let wind = Wind::new(&params, cruise, dt);
    let airspeed = cruise - params.wind_x;
    let (sigma, length) = dryden_scales(params.altitude, params.turbulence);
    let lags = [0usize, 5, 20, 60];
    let chains = 20_000;
    let mut sums = [[0.0f64; 4]; 3];
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(27);
    for _ in 0..chains {
        let mut gust = wind.start(&mut rng);
        let first = wind.velocity(&gust) - Vector3::new(params.wind_x, 0.0, 0.0);
        let mut at_lag = [Vector3::zeros(); 4];
        let mut k = 0;
        for (j, &lag) in lags.iter().enumerate() {
            while k < lag {
                wind.step(&mut gust, &mut rng);
                k += 1;
            }
            at_lag[j] = wind.velocity(&gust) - Vector3::new(params.wind_x, 0.0, 0.0);
        }
        for c in 0..3 {
            for j in 0..4 {
                sums[c][j] += first[c] * at_lag[j][c];
            }
        }
    }
    for c in 0..3 {
        for (j, &lag) in lags.iter().enumerate() {
            let xi = airspeed * lag as f64 * dt / length[c];
            let rho = if c == 0 {
                (-xi).exp()
            } else {
                (1.0 - xi / 2.0) * (-xi).exp()
            };
            let expected = sigma[c].powi(2) * rho;
            let estimate = sums[c][j] / chains as f64;
            // Var(X₀X_τ) = σ⁴(1 + ρ²) for a Gaussian pair.
            let se = sigma[c].powi(2) * ((1.0 + rho * rho) / chains as f64).sqrt();
            let z = (estimate - expected) / se;
            assert!(
                z.abs() < 4.0,
                "component {c}, lag {lag}: {estimate} vs {expected} (z = {z:.2})"
            );
        }
    }
}

/// At small signals the rigid body is the linear model: with the path scaled to 1 cm (swerve
/// and cruise), no wind and no motor lag (a linear effect the paper's model leaves out), both
/// schemes' mean eᵀPe agree within 1% of the linear plant's, realization by realization.
#[test]
fn small_signals_fly_as_the_linear_model() {
    let mut config = SimConfig::paper(10.0).with_plant(ideal()).unwrap();
    config.scenario.swerve_offset = 0.01;
    config.scenario.cruise_speed = 0.01;
    for scheme in [Scheme::proposed(1e-3), Scheme::baseline(6.5)] {
        for seed in 0..5u64 {
            let linear = simulate(&config, &scheme, seed).unwrap().metrics;
            let rigid = simulate(&config, &scheme.on(PlantKind::RigidBody), seed)
                .unwrap()
                .metrics;
            let gap = (rigid.mean_deviation / linear.mean_deviation - 1.0).abs();
            assert!(
                gap < 0.01,
                "seed {seed}: {} vs {}",
                rigid.mean_deviation,
                linear.mean_deviation
            );
            assert!(linear.transmissions > 0);
            assert!(rigid.flight.is_some() && linear.flight.is_none());
        }
    }
}

/// A swerve far beyond the airframe's thrust saturates the rotors: the metric shows it, and
/// the run ends finite (as a crash where the tilt leaves its envelope).
#[test]
fn a_violent_swerve_saturates_the_rotors_and_stays_finite() {
    // Holding height beyond acos(m g / (4 k_f n_max²)) ≈ 59° of tilt asks for more thrust
    // than the rotors give: a wider envelope lets the swerve get there.
    let params = PlantParams {
        crash_tilt_deg: 85.0,
        ..PlantParams::default()
    };
    let mut config = SimConfig::paper(10.0).with_plant(params).unwrap();
    config.scenario.swerve_offset = 30.0;
    config.scenario.swerve_start = 10.0;
    config.scenario.swerve_end = 13.0;
    let run = simulate(&config, &Scheme::proposed(1.0).on(PlantKind::RigidBody), 2).unwrap();
    let flight = run.metrics.flight.unwrap();
    assert!(flight.saturated_slots > 0, "{flight:?}");
    assert!(run.metrics.mean_deviation.is_finite() && run.metrics.mean_input_power.is_finite());
    assert!(flight.propulsion_energy.is_finite() && flight.peak_tilt_deg.is_finite());
    // The same swerve flown gently saturates nothing.
    config.scenario.swerve_offset = 1.0;
    config.scenario.swerve_end = 40.0;
    let calm = simulate(&config, &Scheme::proposed(1.0).on(PlantKind::RigidBody), 2).unwrap();
    assert_eq!(calm.metrics.flight.unwrap().saturated_slots, 0);
}

/// The default two RK4 substeps per slot are converged: the proposed scheme's mean eᵀPe,
/// ‖u_F‖² and propulsion energy over 20 realizations, calm and in light turbulence, are
/// within 1e-3 of 64 substeps' (measured: 3e-5, 3e-4 and 4e-6), far below their Monte
/// Carlo error of several percent; one substep is off by 1–4%.
#[test]
fn two_substeps_are_converged() {
    assert_eq!(PlantParams::default().substeps, 2);
    for turbulence in [0.0, 7.7] {
        let totals = |substeps: u32| {
            let plant = PlantParams {
                substeps,
                turbulence,
                ..PlantParams::default()
            };
            let config = SimConfig::paper(10.0).with_plant(plant).unwrap();
            let scheme = Scheme::proposed(1.0).on(PlantKind::RigidBody);
            (0..20u64).fold([0.0; 3], |mut sum, seed| {
                let m = simulate(&config, &scheme, seed).unwrap().metrics;
                sum[0] += m.mean_deviation;
                sum[1] += m.mean_input_power;
                sum[2] += m.flight.unwrap().propulsion_energy;
                sum
            })
        };
        let (fine, default, coarse) = (totals(64), totals(2), totals(1));
        for k in 0..3 {
            assert!(
                (default[k] / fine[k] - 1.0).abs() < 1e-3,
                "{turbulence}: {default:?} vs {fine:?}"
            );
        }
        assert!(
            (coarse[1] / fine[1] - 1.0).abs() > 5e-3,
            "one substep is visibly coarser"
        );
    }
}

/// The read-off's Euler angles and rates agree with nalgebra's `euler_angles` and with the
/// Euler-rate kinematics evaluated by direct trigonometry, and [`set_euler`] is its inverse
/// (nalgebra's `from_euler_angles` the reference), over attitudes up to 80° of tilt.
#[test]
fn euler_read_off_and_write_agree_with_nalgebra() {
    use eventmimo::airframe::rigid_body::{attitude, euler, set_euler};
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(5);
    let mut uniform = |lo: f64, hi: f64| lo + (hi - lo) * rand::RngExt::random::<f64>(&mut rng);
    for _ in 0..1000 {
        let angles = [uniform(-1.4, 1.4), uniform(-1.4, 1.4), uniform(-3.1, 3.1)];
        let rates = [uniform(-3.0, 3.0), uniform(-3.0, 3.0), uniform(-3.0, 3.0)];
        let mut x = BodyState::zeros();
        set_euler(&mut x, &angles, &rates);
        let reference = UnitQuaternion::from_euler_angles(angles[0], angles[1], angles[2]);
        assert!(attitude(&x).angle_to(&reference) < 1e-14);
        let (got, got_rates) = euler(&x);
        let (r, p, y) = reference.euler_angles();
        for (a, b) in got.iter().zip([r, p, y]) {
            assert!((a - b).abs() < 1e-12, "{got:?} vs {:?}", (r, p, y));
        }
        for (a, b) in got_rates.iter().zip(rates) {
            assert!((a - b).abs() < 1e-11, "{got_rates:?} vs {rates:?}");
        }
    }
}

/// A realization of a sweep that varies fields replays (`run_traced`, what `eventmimo
/// simulate --point-key` runs) in its own point's environment: here the rigid body's 8 m
/// swerve of `experiments/flight.toml`, traced from its sweep point, gives the sweep's own
/// metrics bit for bit for every scheme, and differs from the base scenario's.
#[test]
fn a_varied_sweeps_realization_replays_in_its_environment() {
    use eventmimo::experiments::{Experiment, Replay, point_key, run_point, run_traced};
    let text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/experiments/flight.toml"
    ))
    .unwrap();
    let experiment = Experiment::from_toml(&text)
        .unwrap()
        .with_values(&[("runs", Some(toml::Value::Integer(2)))])
        .unwrap();
    let sweep = experiment
        .sweeps
        .iter()
        .position(|s| s.name == "swerve")
        .unwrap();
    let point = 4;
    let result = run_point(&experiment, sweep, point, &|_: u64| {}).unwrap();
    let p = &experiment.sweeps[sweep].points[point];
    for realization in 0..2u64 {
        let seed = RealizationSeed {
            seed: experiment.seed,
            point: point_key(sweep, point),
            realization,
        };
        for (k, scheme) in result.schemes.iter().enumerate() {
            // A matched baseline replays at the interval the point pooled (the replay
            // command's --interval).
            let replay = Replay {
                only: Some(k),
                interval: scheme.configured_interval,
                threshold: None,
            };
            let runs = run_traced(&experiment, p, seed, Some(sweep), &replay).unwrap();
            let run = runs[k].as_ref().unwrap();
            assert_eq!(
                run.metrics, scheme.realizations[realization as usize],
                "scheme {k}, realization {realization}"
            );
        }
    }
    // The trajectory names the same point: its traced leader swerves 8 m.
    let traces = eventmimo::experiments::run_trajectory(&experiment)
        .unwrap()
        .unwrap();
    let widest = traces[0]
        .records
        .iter()
        .map(|r| r.leader[4])
        .fold(0.0, f64::max);
    assert!((widest - 8.0).abs() < 0.2, "{widest}");
}

/// `eventmimo run experiments/flight.toml` writes the same bytes on 1 and 2 threads (the wind
/// draws from the realization's keyed stream), with the Flight sections, the rigid body's
/// columns, the propulsion-energy figures and the x–y trajectory.
#[test]
fn the_flight_experiment_runs_from_the_command_line() {
    let tmp = tempfile::tempdir().unwrap();
    let (a, b) = (tmp.path().join("one"), tmp.path().join("two"));
    for (dir, threads) in [(&a, "1"), (&b, "2")] {
        let out = std::process::Command::new(env!("CARGO_BIN_EXE_eventmimo"))
            .current_dir(env!("CARGO_MANIFEST_DIR"))
            .args([
                "run",
                "experiments/flight.toml",
                "--runs",
                "3",
                "--threads",
                threads,
            ])
            .arg("--out")
            .arg(dir)
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
    }
    for name in [
        "swerve.csv",
        "speed.csv",
        "turbulence.csv",
        "snr_sweep.csv",
        "report.md",
    ] {
        assert_eq!(
            std::fs::read(a.join(name)).unwrap(),
            std::fs::read(b.join(name)).unwrap(),
            "{name}"
        );
    }
    let report = std::fs::read_to_string(a.join("report.md")).unwrap();
    for heading in [
        "## Flight: the paper's claims on the rigid body",
        "## Flight: the rigid body's envelope",
        "## Flight\n",
    ] {
        assert!(report.contains(heading), "{heading}");
    }
    let swerve = std::fs::read_to_string(a.join("swerve.csv")).unwrap();
    let header: Vec<&str> = swerve.lines().next().unwrap().split(',').collect();
    for column in [
        "plant",
        "propulsion_energy_mean",
        "saturated_fraction_mean",
        "crashes",
    ] {
        assert!(header.contains(&column), "{column}: {header:?}");
    }
    for figure in [
        "swerve_propulsion_energy.png",
        "trajectory_xy.svg",
        "trajectory_xy.tex",
    ] {
        assert!(a.join(figure).exists(), "{figure}");
    }
    // The pgfplots figure draws the linear schemes dashed and the rigid body solid.
    let tex = std::fs::read_to_string(a.join("swerve_deviation.tex")).unwrap();
    let dashed = tex
        .lines()
        .filter(|l| l.starts_with("\\addplot") && l.contains("dashed"))
        .count();
    assert_eq!(dashed, 3, "three linear schemes dashed");
}

/// Dryden's scales at known heights: at 1000 ft the low-altitude form's base
/// `0.177 + 0.000823 h` is 1, so every scale length is 1000 ft and every intensity
/// `σ_w = 0.1 W₂₀`; at 20 m, `L_u` = 116.0619 m and `σ_u/σ_w` = 1.797021 (evaluated apart, in
/// Python); below 10 ft the form takes 10 ft.
#[test]
fn dryden_scales_at_known_heights() {
    let (sigma, length) = dryden_scales(304.8, 15.4);
    for k in 0..3 {
        assert!((length[k] - 304.8).abs() < 1e-9, "{length:?}");
        assert!((sigma[k] - 1.54).abs() < 1e-12, "{sigma:?}");
    }
    let (sigma, length) = dryden_scales(20.0, 10.0);
    assert!((length[0] - 116.061_906).abs() < 1e-5 && length[1] == length[0]);
    assert!((length[2] - 20.0).abs() < 1e-12);
    assert!((sigma[0] / sigma[2] - 1.797_021_339).abs() < 1e-8 && sigma[1] == sigma[0]);
    assert!((sigma[2] - 1.0).abs() < 1e-12);
    assert_eq!(dryden_scales(1.0, 7.7), dryden_scales(3.048, 7.7));
}

/// Parasitic drag pushes along the wind: a level body at rest with the hover thrust in a
/// steady wind `w` accelerates at `(c_D/m)‖w‖w`, and moving with the air it feels none.
#[test]
fn drag_pushes_along_the_wind() {
    let params = PlantParams::default();
    let airframe = Airframe::new(&params, G);
    let n_h = params.hover_speed(G);
    let x = embed(
        &StateVector::zeros(),
        &OutOfPlane::default(),
        0.0,
        0.0,
        &[n_h; 4],
        0.0,
    );
    let wind = Vector3::new(3.0, -2.0, 0.5);
    let dx = airframe.derivative(&x, &[n_h; 4], &wind);
    let accel = Vector3::new(dx[at::VELOCITY], dx[at::VELOCITY + 1], dx[at::VELOCITY + 2]);
    let expected = wind * (params.drag_coefficient / params.mass * wind.norm());
    assert!((accel - expected).norm() < 1e-12, "{accel} vs {expected}");
    let mut moving = x;
    for i in 0..3 {
        moving[at::VELOCITY + i] = wind[i];
    }
    let dx = airframe.derivative(&moving, &[n_h; 4], &wind);
    assert!(dx.fixed_rows::<3>(at::VELOCITY).norm() < 1e-12);
}

/// Turbulence moves the rigid body and nothing else: switched on, it draws from a stream of
/// its own (the linear schemes' numbers do not move), and the rigid body's height error grows
/// many times over (vertical gusts the altitude hold fights).
#[test]
fn turbulence_moves_the_rigid_body_and_nothing_else() {
    let run = |turbulence: f64, plant: PlantKind| {
        let params = PlantParams {
            turbulence,
            ..PlantParams::default()
        };
        let config = SimConfig::paper(10.0).with_plant(params).unwrap();
        simulate(&config, &Scheme::proposed(1.0).on(plant), 3)
            .unwrap()
            .metrics
    };
    assert_eq!(run(0.0, PlantKind::Linear), run(7.7, PlantKind::Linear));
    let (calm, gusty) = (
        run(0.0, PlantKind::RigidBody),
        run(7.7, PlantKind::RigidBody),
    );
    let height = |m: &eventmimo::simulation::RunMetrics| m.flight.unwrap().altitude_error;
    assert!(
        height(&gusty) > 5.0 * height(&calm),
        "{} vs {}",
        height(&gusty),
        height(&calm)
    );
}

/// The tilt is the angle between the body's z axis and the world's, `acos(cos φ_r cos θ)`.
#[test]
fn tilt_is_the_angle_from_upright() {
    let mut s = StateVector::zeros();
    s[2] = 0.3;
    s[6] = 0.2;
    let x = embed(
        &s,
        &OutOfPlane {
            yaw: 1.0,
            ..OutOfPlane::default()
        },
        0.0,
        0.0,
        &[0.0; 4],
        0.0,
    );
    let expected = (0.3f64.cos() * 0.2f64.cos()).acos();
    assert!((eventmimo::airframe::rigid_body::tilt(&x) - expected).abs() < 1e-12);
}

/// A follower that leaves the envelope ends the realization: at 6 m/s of cruise the
/// proposed scheme's follower tilts past 60° (its leader, the baseline's too, does not), so
/// its run is cut short and flagged, while the baseline's flies the whole horizon.
#[test]
fn a_follower_leaving_the_envelope_ends_its_run() {
    let mut config = SimConfig::paper(10.0)
        .with_plant(PlantParams::default())
        .unwrap();
    config.scenario.cruise_speed = 6.0;
    let proposed = simulate(&config, &Scheme::proposed(1.0).on(PlantKind::RigidBody), 0)
        .unwrap()
        .metrics;
    let baseline = simulate(&config, &Scheme::baseline(2.0).on(PlantKind::RigidBody), 0)
        .unwrap()
        .metrics;
    let (p, b) = (proposed.flight.unwrap(), baseline.flight.unwrap());
    assert!(
        p.crashed && proposed.slots < 500 && p.peak_tilt_deg > 60.0,
        "{p:?}"
    );
    assert!(
        !b.crashed && baseline.slots == 500 && b.peak_tilt_deg < 60.0,
        "{b:?}"
    );
    assert!(proposed.mean_deviation.is_finite() && p.propulsion_energy.is_finite());
}

/// A scheme's plant is written where the scheme is (unit files, failure records) only when
/// it is the rigid body, so that the paper's records keep their bytes.
#[test]
fn a_schemes_plant_is_written_only_off_the_paper() {
    let linear = serde_json::to_string(&Scheme::proposed(1.0)).unwrap();
    assert!(!linear.contains("plant"), "{linear}");
    let rigid = serde_json::to_string(&Scheme::proposed(1.0).on(PlantKind::RigidBody)).unwrap();
    assert!(rigid.contains("\"plant\":\"rigid_body\""), "{rigid}");
    let back: Scheme = serde_json::from_str(&rigid).unwrap();
    assert_eq!(back.plant, PlantKind::RigidBody);
}

/// A leader that leaves the envelope ends the realization too: a 30 m swerve in 3 s tilts the
/// leader past 60° while the follower, which sees it late, stays far inside.
#[test]
fn a_leader_leaving_the_envelope_ends_the_run() {
    let mut config = SimConfig::paper(10.0)
        .with_plant(PlantParams::default())
        .unwrap();
    config.scenario.swerve_offset = 30.0;
    config.scenario.swerve_end = 13.0;
    let run = simulate(&config, &Scheme::proposed(1.0).on(PlantKind::RigidBody), 2)
        .unwrap()
        .metrics;
    let flight = run.flight.unwrap();
    assert!(flight.crashed && run.slots < 150, "{run:?}");
    assert!(
        flight.peak_tilt_deg < 45.0,
        "the follower's own tilt: {flight:?}"
    );
}

/// The reported height error is the root mean square of the follower's height over the slots
/// flown, as the full state shows it slot by slot.
#[test]
fn the_height_error_is_the_rms_of_the_followers_height() {
    let params = PlantParams {
        turbulence: 7.7,
        ..PlantParams::default()
    };
    let scenario = Scenario::default();
    let streams = Streams::new(RealizationSeed::from(9));
    let start = scenario.leader_initial();
    let mut pair = RigidBodyPair::new(&params, G, &scenario, 0.1, &start, &start, &streams);
    let (mut leader, mut follower) = (start, start);
    let zero = StateVector::zeros();
    let mut squares = 0.0;
    let slots = 300u64;
    for slot in 0..slots {
        let u = InputVector::new(0.01, -0.01);
        pair.step(slot, &mut leader, &u, &zero, &mut follower, &u, &zero);
        squares += pair.follower()[at::POSITION + 2].powi(2);
    }
    let rms = (squares / slots as f64).sqrt();
    let reported = pair.metrics(slots).unwrap().altitude_error;
    assert!(rms > 1e-3, "the gusts move the height: {rms}");
    assert!((reported / rms - 1.0).abs() < 1e-12, "{reported} vs {rms}");
}

/// The validator admits what can hover and refuses what cannot: a rotor floor of 500 rad/s
/// (below the hover speed) is valid and one of 1900 rad/s is not, an efficiency of 1 is valid
/// and 0 is not, and a crash envelope of 0° is refused.
#[test]
fn the_validator_admits_real_rotor_floors_and_refuses_zero_efficiency_and_envelope() {
    let field = |p: PlantParams| p.validate(G).err().map(|e| e.field);
    let cases = [
        (
            PlantParams {
                rotor_speed_min: 500.0,
                ..PlantParams::default()
            },
            None,
        ),
        (
            PlantParams {
                rotor_speed_min: 1900.0,
                ..PlantParams::default()
            },
            Some("rotor_speed_min"),
        ),
        (
            PlantParams {
                motor_efficiency: 1.0,
                ..PlantParams::default()
            },
            None,
        ),
        (
            PlantParams {
                motor_efficiency: 0.0,
                ..PlantParams::default()
            },
            Some("motor_efficiency"),
        ),
        (
            PlantParams {
                crash_tilt_deg: 0.0,
                ..PlantParams::default()
            },
            Some("crash_tilt_deg"),
        ),
    ];
    for (params, expected) in cases {
        assert_eq!(field(params), expected, "{params:?}");
    }
}
