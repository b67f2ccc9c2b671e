//! Prints the STATE frames the emulator's encoder makes for one plant state, a JSON line each
//! (`{"id": 512, "data": "hex"}`): `encode_state X0 .. X15` in the model's order (four wheel
//! heaves, seat, heave, pitch, roll, then their rates). Built against a variant database
//! (`SUSPENSION_DBC`), it shows what that build sends.

use std::process::ExitCode;

use plant_emulator::frames::StateEncoder;

fn main() -> ExitCode {
    let values: Option<Vec<f64>> = std::env::args().skip(1).map(|a| a.parse().ok()).collect();
    let Some(state) = values.and_then(|v| <[f64; 16]>::try_from(v).ok()) else {
        eprintln!("usage: encode_state X0 .. X15 (sixteen numbers)");
        return ExitCode::from(2);
    };
    for frame in StateEncoder::new().encode(&state) {
        let hex: String = frame.data().iter().map(|b| format!("{b:02x}")).collect();
        println!("{{\"id\": {}, \"data\": \"{hex}\"}}", frame.id().raw());
    }
    ExitCode::SUCCESS
}
