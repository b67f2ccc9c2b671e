//! Every fuzz target over its corpus (`fuzz/corpus/TARGET/`) on stable Rust: the inputs the
//! fuzzer kept, and the seeds, run through the same functions the libFuzzer binaries call.
//! A panic is a failed test; so is a target without a corpus.

use std::path::Path;

#[test]
fn every_fuzz_target_runs_its_corpus_without_a_panic() {
    let corpus = Path::new(env!("CARGO_MANIFEST_DIR")).join("../fuzz/corpus");
    for (name, target) in hil::fuzzing::TARGETS {
        let dir = corpus.join(name);
        let mut inputs: Vec<_> = std::fs::read_dir(&dir)
            .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
            .map(|entry| entry.unwrap().path())
            .collect();
        inputs.sort();
        assert!(!inputs.is_empty(), "{name}: an empty corpus");
        for input in &inputs {
            let data = std::fs::read(input).unwrap();
            let outcome = std::panic::catch_unwind(|| target(&data));
            assert!(outcome.is_ok(), "{name} panicked on {}", input.display());
        }
        eprintln!("{name}: {} inputs", inputs.len());
    }
}
