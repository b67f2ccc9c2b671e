//! The paper's own figures: Table I verbatim (RMS displacement, RMS acceleration and PI of
//! passive, semi-active and ANFSMC, the seat with and without its controller) and the peak
//! displacements its text gives for passive and ANFSMC. Nothing here is recomputed: the
//! printed PI is not ½·RMS_acc² in three rows.

use serde::Serialize;

/// One row of Table I.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct PaperRow {
    /// RMS displacement, m or rad.
    pub rms_disp: f64,
    /// RMS acceleration, m/s² or rad/s².
    pub rms_acc: f64,
    /// The printed performance index.
    pub pi: f64,
}

/// The laws of Table I.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PaperLaw {
    /// No active force.
    Passive,
    /// The paper's semi-active suspension.
    SemiActive,
    /// The paper's ANFSMC.
    Anfsmc,
}

impl PaperLaw {
    /// In table order.
    pub const ALL: [PaperLaw; 3] = [PaperLaw::Passive, PaperLaw::SemiActive, PaperLaw::Anfsmc];

    /// Its key in `table1.json`: our name of the law it is compared with.
    pub fn key(self) -> &'static str {
        match self {
            PaperLaw::Passive => "passive",
            PaperLaw::SemiActive => "semi-active",
            PaperLaw::Anfsmc => "anfsmc",
        }
    }

    /// The name Table I prints.
    pub fn printed(self) -> &'static str {
        match self {
            PaperLaw::Passive => "passive",
            PaperLaw::SemiActive => "semi-active",
            PaperLaw::Anfsmc => "ANFSMC",
        }
    }
}

/// Outputs in table order.
pub const OUTPUTS: [&str; 4] = ["seat", "heave", "pitch", "roll"];

const fn row(rms_disp: f64, rms_acc: f64, pi: f64) -> PaperRow {
    PaperRow {
        rms_disp,
        rms_acc,
        pi,
    }
}

/// Table I, per output (seat with its controller, heave, pitch, roll), per law in
/// [`PaperLaw::ALL`] order.
pub const TABLE_I: [[PaperRow; 3]; 4] = [
    [
        row(0.0166, 1.5509, 1.2026),
        row(0.0134, 1.1970, 0.7165),
        row(0.0071, 0.6017, 0.1810),
    ],
    [
        row(0.0117, 0.5421, 0.1470),
        row(0.0099, 0.4496, 0.1011),
        row(0.0039, 0.2683, 0.0360),
    ],
    [
        row(0.0084, 0.4593, 0.1055),
        row(0.0079, 0.4584, 0.1051),
        row(0.0021, 0.2027, 0.0265),
    ],
    [
        row(0.0146, 0.8168, 0.337),
        row(0.0139, 0.7066, 0.4993),
        row(0.0034, 0.3197, 0.0511),
    ],
];

/// Table I's seat rows without the seat's own controller ("woc"), per law.
pub const SEAT_WITHOUT_CONTROLLER: [PaperRow; 3] = [
    row(0.0166, 1.5509, 1.2026),
    row(0.0134, 1.1970, 0.7165),
    row(0.0074, 0.6317, 0.1995),
];

/// Peak displacements from the paper's text, per output: (passive, ANFSMC).
pub const PEAKS: [(f64, f64); 4] = [
    (0.084, 0.025),
    (0.065, 0.019),
    (0.035, 0.013),
    (0.062, 0.020),
];

/// The row of `law` for output `o` (0 seat, 1 heave, 2 pitch, 3 roll).
pub fn figures(law: PaperLaw, o: usize) -> PaperRow {
    TABLE_I[o][law as usize]
}

/// The paper's peak displacement of `law` for output `o`, where its text gives one.
pub fn peak(law: PaperLaw, o: usize) -> Option<f64> {
    match law {
        PaperLaw::Passive => Some(PEAKS[o].0),
        PaperLaw::SemiActive => None,
        PaperLaw::Anfsmc => Some(PEAKS[o].1),
    }
}

/// The paper's RMS reductions of `law` against passive, %, per output: (displacement,
/// acceleration).
pub fn reductions(law: PaperLaw) -> [(f64, f64); 4] {
    std::array::from_fn(|o| {
        let (ours, passive) = (figures(law, o), figures(PaperLaw::Passive, o));
        (
            100.0 * (1.0 - ours.rms_disp / passive.rms_disp),
            100.0 * (1.0 - ours.rms_acc / passive.rms_acc),
        )
    })
}

/// The paper's RMS reductions of ANFSMC against passive, %, per output.
pub fn anfsmc_reductions() -> [(f64, f64); 4] {
    reductions(PaperLaw::Anfsmc)
}
