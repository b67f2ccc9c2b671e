//! The paper's performance indices (Table I) and the ones a suspension engineer adds.
//!
//! For seat, heave, pitch and roll: peak displacement, RMS displacement, RMS acceleration and
//! PI = ½ (1/T) ∫ a² dt (Q = I), which is ½ RMS_acc². RMS = sqrt((1/T) ∫ x² dt). Beyond the
//! paper: suspension travel peak (against the rattle space), dynamic tyre load (RMS over
//! static, worst wheel), peak device force and mean absolute device power over the corners,
//! ISO 2631-1 Wk-weighted seat RMS acceleration and VDV = (∫ a_w⁴ dt)^¼. Sampled at the
//! plant step.

use serde::{Deserialize, Serialize};

use crate::model::{Car, Internals, State, DOF, HEAVE, PITCH, ROLL, SEAT};
use crate::wk::WkFilter;

/// Indices of one output.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct OutputMetrics {
    /// Largest |x|.
    pub peak_disp: f64,
    /// RMS of x.
    pub rms_disp: f64,
    /// RMS of ẍ.
    pub rms_acc: f64,
    /// ½ (1/T) ∫ ẍ² dt.
    pub pi: f64,
}

/// Every index of a run, SI units.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Metrics {
    /// Seat heave, m.
    pub seat: OutputMetrics,
    /// Body heave, m.
    pub heave: OutputMetrics,
    /// Body pitch, rad.
    pub pitch: OutputMetrics,
    /// Body roll, rad.
    pub roll: OutputMetrics,
    /// Largest |suspension deflection| of any corner, m.
    pub travel_peak: f64,
    /// Largest |device force| of any corner, N.
    pub force_peak: f64,
    /// Mean over time of Σ |device force × deflection rate| over the corners, W.
    pub power_mean: f64,
    /// RMS dynamic tyre load over static load, worst wheel.
    pub tyre_load_ratio: f64,
    /// Wk-weighted seat acceleration, RMS, m/s².
    pub seat_wk_rms: f64,
    /// Seat vibration dose value, m/s^1.75.
    pub seat_vdv: f64,
}

#[derive(Debug, Clone, Copy, Default)]
struct Channel {
    peak: f64,
    sum_x2: f64,
    sum_a2: f64,
}

impl Channel {
    fn add(&mut self, x: f64, a: f64) {
        self.peak = self.peak.max(x.abs());
        self.sum_x2 += x * x;
        self.sum_a2 += a * a;
    }

    fn finish(&self, samples: f64) -> OutputMetrics {
        let mean_a2 = self.sum_a2 / samples;
        OutputMetrics {
            peak_disp: self.peak,
            rms_disp: (self.sum_x2 / samples).sqrt(),
            rms_acc: mean_a2.sqrt(),
            pi: 0.5 * mean_a2,
        }
    }
}

/// Accumulates the indices step by step, without allocating.
#[derive(Debug, Clone)]
pub struct MetricsRecorder {
    dt: f64,
    samples: u64,
    channels: [Channel; 4],
    travel_peak: f64,
    force_peak: f64,
    power_sum: f64,
    tyre_dynamic_sq: [f64; 4],
    static_load: [f64; 4],
    wk: WkFilter,
    wk_sq: f64,
    wk_4: f64,
}

impl MetricsRecorder {
    /// A recorder for a car sampled every `dt` seconds.
    pub fn new(car: &Car, dt: f64) -> Self {
        MetricsRecorder {
            dt,
            samples: 0,
            channels: [Channel::default(); 4],
            travel_peak: 0.0,
            force_peak: 0.0,
            power_sum: 0.0,
            tyre_dynamic_sq: [0.0; 4],
            static_load: std::array::from_fn(|i| car.static_tyre_load(i)),
            wk: WkFilter::new(1.0 / dt),
            wk_sq: 0.0,
            wk_4: 0.0,
        }
    }

    /// One sample: the state, its derivative and the forces at that instant.
    pub fn record(&mut self, x: &State, dx: &State, internals: &Internals) {
        self.samples += 1;
        for (channel, dof) in self.channels.iter_mut().zip([SEAT, HEAVE, PITCH, ROLL]) {
            channel.add(x[dof], dx[DOF + dof]);
        }
        let mut power = 0.0;
        for i in 0..4 {
            self.travel_peak = self.travel_peak.max(internals.deflection[i].abs());
            self.force_peak = self.force_peak.max(internals.device_force[i].abs());
            power += (internals.device_force[i] * internals.deflection_rate[i]).abs();
            let dynamic = internals.contact_force[i] - self.static_load[i];
            self.tyre_dynamic_sq[i] += dynamic * dynamic;
        }
        self.power_sum += power;
        let weighted = self.wk.process(dx[DOF + SEAT]);
        self.wk_sq += weighted * weighted;
        self.wk_4 += weighted.powi(4);
    }

    /// The indices so far.
    pub fn finish(&self) -> Metrics {
        let n = self.samples.max(1) as f64;
        let [seat, heave, pitch, roll] = self.channels.map(|c| c.finish(n));
        let tyre_load_ratio = (0..4)
            .map(|i| (self.tyre_dynamic_sq[i] / n).sqrt() / self.static_load[i])
            .fold(0.0, f64::max);
        Metrics {
            seat,
            heave,
            pitch,
            roll,
            travel_peak: self.travel_peak,
            force_peak: self.force_peak,
            power_mean: self.power_sum / n,
            tyre_load_ratio,
            seat_wk_rms: (self.wk_sq / n).sqrt(),
            seat_vdv: (self.wk_4 * self.dt).powf(0.25),
        }
    }
}
