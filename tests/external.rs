//! A precoder or trigger from outside the crate (SPEC 14; what the Python package plugs in):
//! an `F` of unknown structure that equals a built-in one is treated as the built-in one —
//! its information keeps the filter's axis blocks — so it follows the built-in scheme to
//! rounding; a failing trigger stops the realization at its slot.

use eventmimo::estimation::Prior;
use eventmimo::link::{ChannelMatrix, LinkAllocator, PrecoderMatrix};
use eventmimo::model::Model;
use eventmimo::precoding::{
    Allocation, LyapunovDrift, Precoder, PrecodingError, WaterFilling, external,
};
use eventmimo::simulation::{Scheme, SimConfig, SimError, simulate_custom, simulate_with_trace};
use eventmimo::trigger::{SlotState, Trigger, TriggerError};
use nalgebra::{DefaultAllocator, Dim, DimSub, U1};

/// A built-in precoder whose structure is forgotten: its `F` with the information computed
/// from `F` in full, as for a precoder written in Python.
struct Unstructured<P>(P);

impl<P, NF: Dim, NL: DimSub<U1>> Precoder<NF, NL> for Unstructured<P>
where
    P: Precoder<NF, NL>,
    DefaultAllocator: LinkAllocator<NF, NL>,
{
    fn precode(
        &mut self,
        h: &ChannelMatrix<NF, NL>,
        prior: &Prior,
        noise_variance: f64,
        power: f64,
        f: &mut PrecoderMatrix<NL>,
    ) -> Result<Allocation, PrecodingError> {
        self.0.precode(h, prior, noise_variance, power, f)?;
        external::check_output(f, power)?;
        Ok(external::unstructured(h, f, noise_variance))
    }
}

fn relative(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs().max(f64::MIN_POSITIVE)
}

#[test]
fn an_unstructured_copy_of_a_built_in_precoder_follows_it_to_rounding() {
    for snr_db in [-4.77, 10.0, 30.0] {
        let config = SimConfig::paper(snr_db);
        for (scheme, realization) in [(Scheme::proposed(1.0), 0u64), (Scheme::baseline(10.0), 1)] {
            let built_in = simulate_with_trace(&config, &scheme, realization).unwrap();
            let mut trigger = scheme.instantiate().unwrap();
            let copy = if scheme.precoder == Scheme::proposed(1.0).precoder {
                simulate_custom(
                    &config,
                    &mut Unstructured(LyapunovDrift),
                    &mut trigger,
                    realization,
                    true,
                )
            } else {
                simulate_custom(
                    &config,
                    &mut Unstructured(WaterFilling),
                    &mut trigger,
                    realization,
                    true,
                )
            }
            .unwrap();
            let (a, b) = (built_in.metrics, copy.metrics);
            assert_eq!(
                a.transmissions, b.transmissions,
                "{snr_db} dB: the same decisions"
            );
            for (x, y, what) in [
                (a.mean_deviation, b.mean_deviation, "eᵀPe"),
                (a.mean_input_power, b.mean_input_power, "‖u_F‖²"),
                (a.energy, b.energy, "energy"),
            ] {
                assert!(
                    relative(y, x) < 1e-12,
                    "{snr_db} dB {what}: {x} against {y}"
                );
            }
            let scale = built_in.final_covariance.amax();
            assert!((built_in.final_covariance - copy.final_covariance).amax() < 1e-12 * scale);
        }
    }
}

#[test]
fn information_between_blocks_is_kept_unless_it_is_rounding() {
    use eventmimo::estimation::{Information, InformationMatrix, KalmanFilter};
    use eventmimo::plant::{StateMatrix, StateVector, index};
    // Identity dynamics, no noise, Σ = I: every state is a block of its own.
    let (a, b) = (index::S_X, index::S_Y);
    let update = |cross: f64| {
        let mut j = StateMatrix::zeros();
        j[(a, a)] = 1.0;
        j[(b, b)] = 1.0;
        j[(a, b)] = cross;
        j[(b, a)] = cross;
        let mut filter = KalmanFilter::new(
            StateMatrix::identity(),
            StateMatrix::zeros(),
            StateVector::zeros(),
            StateMatrix::identity(),
        );
        let prior = filter.prior();
        let observation = Information {
            matrix: InformationMatrix::Full(j),
            vector: StateVector::zeros(),
        };
        filter.update(&observation, &prior).unwrap();
        *filter.covariance()
    };
    // An F that sends the sum of two states of different axes couples them: Σ⁺ = (I + J)⁻¹
    // on the pair, [[2, −1], [−1, 2]]/3.
    let coupled = update(1.0);
    assert!(
        (coupled[(a, b)] + 1.0 / 3.0).abs() < 1e-14,
        "{}",
        coupled[(a, b)]
    );
    assert!((coupled[(a, a)] - 2.0 / 3.0).abs() < 1e-14);
    // A coupling at rounding level is rounding: the blocks stay, exactly.
    let rounding = update(1e-17);
    assert_eq!(rounding[(a, b)], 0.0);
    assert!((rounding[(a, a)] - 0.5).abs() < 1e-15);
    // Just above the tolerance it is information.
    assert!(update(1e-11)[(a, b)] != 0.0);
}

struct FailsAt(u64);

impl Trigger for FailsAt {
    fn decide(&mut self, _: &Model, _: &SlotState<'_>) -> bool {
        true
    }
    fn try_decide(&mut self, _: &Model, state: &SlotState<'_>) -> Result<bool, TriggerError> {
        if state.slot == self.0 {
            Err(TriggerError { reason: "planted" })
        } else {
            Ok(true)
        }
    }
}

#[test]
fn a_failing_trigger_stops_the_realization_at_its_slot() {
    let config = SimConfig::paper(10.0);
    let err = simulate_custom(&config, &mut LyapunovDrift, &mut FailsAt(7), 0, false).unwrap_err();
    assert_eq!(
        err,
        SimError::Trigger {
            slot: 7,
            source: TriggerError { reason: "planted" }
        }
    );
    assert!(err.to_string().contains("slot 7") && err.to_string().contains("planted"));
}
