//! The paper's own figures (Table I and text): passive and ANFSMC, seat, heave, pitch, roll.
//! PI there equals ½·RMS_acc² in every row but one, which is how it is computed here.

/// Peak displacement, RMS displacement, RMS acceleration of one output.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PaperFigures {
    /// Peak displacement.
    pub peak: f64,
    /// RMS displacement.
    pub rms_disp: f64,
    /// RMS acceleration.
    pub rms_acc: f64,
}

impl PaperFigures {
    /// ½ RMS_acc².
    pub fn pi(&self) -> f64 {
        0.5 * self.rms_acc * self.rms_acc
    }
}

/// Outputs in table order.
pub const OUTPUTS: [&str; 4] = ["seat", "heave", "pitch", "roll"];

/// Passive car, per output.
pub const PASSIVE: [PaperFigures; 4] = [
    PaperFigures {
        peak: 0.084,
        rms_disp: 0.0166,
        rms_acc: 1.5509,
    },
    PaperFigures {
        peak: 0.065,
        rms_disp: 0.0117,
        rms_acc: 0.5421,
    },
    PaperFigures {
        peak: 0.035,
        rms_disp: 0.0084,
        rms_acc: 0.4593,
    },
    PaperFigures {
        peak: 0.062,
        rms_disp: 0.0146,
        rms_acc: 0.8168,
    },
];

/// ANFSMC, per output.
pub const ANFSMC: [PaperFigures; 4] = [
    PaperFigures {
        peak: 0.025,
        rms_disp: 0.0071,
        rms_acc: 0.6017,
    },
    PaperFigures {
        peak: 0.019,
        rms_disp: 0.0039,
        rms_acc: 0.2683,
    },
    PaperFigures {
        peak: 0.013,
        rms_disp: 0.0021,
        rms_acc: 0.2027,
    },
    PaperFigures {
        peak: 0.020,
        rms_disp: 0.0034,
        rms_acc: 0.3197,
    },
];

/// The paper's RMS reductions of ANFSMC against passive, %, per output: (displacement, acceleration).
pub fn anfsmc_reductions() -> [(f64, f64); 4] {
    std::array::from_fn(|i| {
        (
            100.0 * (1.0 - ANFSMC[i].rms_disp / PASSIVE[i].rms_disp),
            100.0 * (1.0 - ANFSMC[i].rms_acc / PASSIVE[i].rms_acc),
        )
    })
}
