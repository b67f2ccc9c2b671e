//! `anfsmc` is the paper's law as printed: per channel, eq. 19 alone, computed here again
//! from eqs. 16-19 for random inputs and parameters; with k = 0 it commands nothing.

use suspd::laws::anfsmc::Anfsmc;
use suspd::laws::config::AnfsmcConfig;
use suspd::laws::{build, LawConfig, LawName};
use suspd::{Measurement, Vehicle};

/// xorshift in [-1, 1).
struct Random(u64);

impl Random {
    fn next(&mut self) -> f64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        (self.0 >> 11) as f64 / (1u64 << 52) as f64 - 1.0
    }

    /// In [lo, hi).
    fn between(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * 0.5 * (self.next() + 1.0)
    }
}

fn measurement(r: &mut Random) -> Measurement {
    Measurement {
        heave: 0.05 * r.next(),
        pitch: 0.02 * r.next(),
        roll: 0.02 * r.next(),
        seat: 0.05 * r.next(),
        wheel: std::array::from_fn(|_| 0.05 * r.next()),
        heave_rate: 0.5 * r.next(),
        pitch_rate: 0.3 * r.next(),
        roll_rate: 0.3 * r.next(),
        seat_rate: 0.5 * r.next(),
        wheel_rate: std::array::from_fn(|_| 2.0 * r.next()),
    }
}

fn random_config(r: &mut Random) -> AnfsmcConfig {
    let mut c = AnfsmcConfig::default();
    for ch in 0..4 {
        c.error_scale[ch] = r.between(0.005, 0.05);
        c.rate_scale[ch] = r.between(0.05, 0.5);
        c.k[ch] = r.between(0.5, 20.0);
        c.lambda[ch] = r.between(1.0, 15.0);
        c.psi[ch] = r.between(0.05, 0.5);
    }
    c.sets = 2 + (r.between(0.0, 3.0) as usize);
    c
}

/// Eq. 16-19 for one channel: Gaussian sets μᵢⱼ(xᵢ) = exp(−(xᵢ − gᵢⱼ)²/(2σᵢⱼ²)), rule
/// (a, b) firing μ₁ₐ·μ₂ᵦ, consequent pₗ = wₗ·k·tanh((ė + λₗe + cₗ)/ψₗ), output
/// Σ μₗpₗ / Σ μₗ. The paper's u acts against the output; here a positive force lifts the
/// body, so the force is −u, and k is per unit of the channel's inertia.
#[allow(clippy::too_many_arguments)]
fn eq19(
    net: &suspd::laws::anfsmc::Network,
    sets: usize,
    k: f64,
    inertia: f64,
    e: f64,
    e_rate: f64,
    x: [f64; 2],
) -> f64 {
    let mu = |input: usize, j: usize| {
        let d = x[input] - net.g[input][j];
        (-d * d / (2.0 * net.sigma[input][j].powi(2))).exp()
    };
    let (mut num, mut den) = (0.0, 0.0);
    for a in 0..sets {
        for b in 0..sets {
            let l = a * sets + b;
            let firing = mu(0, a) * mu(1, b);
            let p = net.w[l]
                * inertia
                * k
                * ((e_rate + net.lambda[l] * e + net.c[l]) / net.psi[l]).tanh();
            num += firing * p;
            den += firing;
        }
    }
    -num / den
}

#[test]
fn anfsmc_is_equation_19_for_random_inputs_and_parameters() {
    let vehicle = Vehicle::default();
    let inertia = [
        vehicle.body_mass,
        vehicle.pitch_inertia,
        vehicle.roll_inertia,
        vehicle.seat_mass,
    ];
    let mut r = Random(0x5eed_1234_abcd_0001);
    let mut worst: f64 = 0.0;
    for case in 0..300 {
        let config = random_config(&mut r);
        let adapt = case % 2 == 0;
        let mut law = Anfsmc::printed(&config, &vehicle, adapt).expect("the default corners");
        let mut networks = law.networks();
        for net in &mut networks {
            for input in 0..2 {
                for j in 0..config.sets {
                    net.g[input][j] = r.between(-1.5, 1.5);
                    net.sigma[input][j] = r.between(0.2, 2.0);
                }
            }
            for l in 0..config.sets * config.sets {
                net.w[l] = r.between(0.2, 3.0);
                net.lambda[l] = r.between(0.5, 20.0);
                net.c[l] = r.between(-0.2, 0.2);
                net.psi[l] = r.between(0.02, 1.0);
            }
        }
        law.set_networks(&networks).expect("the law's own shape");
        let networks = law.networks();
        let m = measurement(&mut r);
        let errors = [
            (m.heave, m.heave_rate),
            (m.pitch, m.pitch_rate),
            (m.roll, m.roll_rate),
            (m.seat, m.seat_rate),
        ];
        let expected: Vec<f64> = (0..4)
            .map(|ch| {
                let (e, e_rate) = errors[ch];
                let x = [e / config.error_scale[ch], e_rate / config.rate_scale[ch]];
                eq19(
                    &networks[ch],
                    config.sets,
                    config.k[ch],
                    inertia[ch],
                    e,
                    e_rate,
                    x,
                )
            })
            .collect();
        // With adaptation on, the output is that of the parameters before this cycle's step.
        let got = law.channel_forces(&m, 0.002);
        for ch in 0..4 {
            // Relative to the largest term, M·k·max w: the sum may cancel to near zero.
            let scale = inertia[ch] * config.k[ch] * 3.0;
            let error = (got[ch] - expected[ch]).abs() / scale;
            worst = worst.max(error);
            assert!(
                error < 1e-12,
                "case {case} channel {ch}: law {} vs eq. 19 {}",
                got[ch],
                expected[ch]
            );
        }
    }
    eprintln!("largest relative difference from eq. 19: {worst:.2e}");
}

#[test]
fn with_k_zero_the_papers_law_commands_exactly_nothing_and_the_equivalent_control_form_does() {
    let vehicle = Vehicle::default();
    let mut config = LawConfig::default();
    config.anfsmc.k = [0.0; 4];
    config.anfsmc_eq.network.k = [0.0; 4];
    let mut printed = build(LawName::Anfsmc, &config, &vehicle, 0.002).unwrap();
    let mut hybrid = build(LawName::AnfsmcEq, &config, &vehicle, 0.002).unwrap();
    let mut r = Random(77);
    let mut hybrid_moved = false;
    for _ in 0..2000 {
        let m = measurement(&mut r);
        let command = printed.step(&m, 0.002);
        assert_eq!(command.corners, [0.0; 4]);
        assert_eq!(command.seat, 0.0);
        let other = hybrid.step(&m, 0.002);
        hybrid_moved |= other.corners.iter().any(|f| f.abs() > 1.0);
    }
    // The same check on anfsmc-eq fails: its equivalent control is not the network's.
    assert!(
        hybrid_moved,
        "anfsmc-eq's equivalent control acts with k = 0"
    );
}
