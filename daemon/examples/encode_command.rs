//! Prints the COMMAND frames suspd's encoder makes for one command, a JSON line each
//! (`{"id": 256, "data": "hex"}`): `encode_command force|damping FL FR RL RR SEAT`.
//! Built against a variant database (`SUSPENSION_DBC`), it shows what that build sends.

use std::process::ExitCode;

use suspd::frames::CommandEncoder;
use suspd::{Command, CornerMode};

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let mode = match args.first().map(String::as_str) {
        Some("force") => CornerMode::Force,
        Some("damping") => CornerMode::Damping,
        _ => {
            eprintln!("usage: encode_command force|damping FL FR RL RR SEAT");
            return ExitCode::from(2);
        }
    };
    let values: Option<Vec<f64>> = args[1..].iter().map(|a| a.parse().ok()).collect();
    let Some([fl, fr, rl, rr, seat]) = values.and_then(|v| <[f64; 5]>::try_from(v).ok()) else {
        eprintln!("usage: encode_command force|damping FL FR RL RR SEAT (five numbers)");
        return ExitCode::from(2);
    };
    let command = Command {
        mode,
        corners: [fl, fr, rl, rr],
        seat,
    };
    for frame in CommandEncoder::new().encode(&command) {
        let hex: String = frame.data().iter().map(|b| format!("{b:02x}")).collect();
        println!("{{\"id\": {}, \"data\": \"{hex}\"}}", frame.id().raw());
    }
    ExitCode::SUCCESS
}
