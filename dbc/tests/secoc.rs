//! Authenticated commands at the codec level: every forged, replayed and reordered frame is
//! refused and counted by kind, every authentic one accepted, across restarts of both sides.

#![allow(clippy::unwrap_used)] // test code: a failed unwrap is a failed test

use suspension_dbc::e2e::E2eSender;
use suspension_dbc::secoc::{CommandKey, CommandSigner, CommandVerifier, StateFile, MAC_LEN};
use suspension_dbc::{AuthMode, AuthVerdict, SuspCmdAuth};

const FRAMES: usize = 10_000;
const KEY: [u8; 16] = *b"suspd-test-key!!";

/// SplitMix64: deterministic test values without a dependency.
struct Rng(u64);
impl Rng {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    fn force(&mut self) -> f64 {
        (self.next() % 4000) as f64 - 2000.0
    }
}

/// A command as suspd builds one: values, E2E, then the seal.
fn command(rng: &mut Rng, e2e: &mut E2eSender, signer: &mut CommandSigner) -> SuspCmdAuth {
    let mut cmd = SuspCmdAuth::new();
    cmd.set_auth_mode_value(AuthMode::Force);
    cmd.set_auth_force_fl(rng.force()).unwrap();
    cmd.set_auth_force_fr(rng.force()).unwrap();
    cmd.set_auth_force_rl(rng.force()).unwrap();
    cmd.set_auth_force_rr(rng.force()).unwrap();
    cmd.set_auth_force_seat(rng.force() / 4.0).unwrap();
    e2e.protect(SuspCmdAuth::SPEC, cmd.bytes_mut());
    signer.sign(&mut cmd).unwrap();
    cmd
}

fn synced(signer: &mut CommandSigner, verifier: &mut CommandVerifier, nonce: u64) {
    let request = verifier.request_sync(nonce);
    let response = signer.answer(&request).unwrap();
    verifier.accept_sync(&response).unwrap();
}

fn count(verifier: &CommandVerifier, verdict: AuthVerdict) -> u64 {
    verifier.counts()[verdict.index()]
}

struct Bench {
    rng: Rng,
    e2e: E2eSender,
    signer: CommandSigner,
    verifier: CommandVerifier,
}

impl Bench {
    fn new(seed: u64) -> Self {
        let mut signer = CommandSigner::new(CommandKey::new(KEY), 1);
        let mut verifier = CommandVerifier::new(CommandKey::new(KEY), 0);
        synced(&mut signer, &mut verifier, seed);
        Self {
            rng: Rng(seed),
            e2e: E2eSender::new(),
            signer,
            verifier,
        }
    }

    fn authentic(&mut self) -> SuspCmdAuth {
        command(&mut self.rng, &mut self.e2e, &mut self.signer)
    }

    /// Sends `forged` versions of authentic frames between authentic ones: each forgery is
    /// refused as `expected`, and the authentic frames all still pass.
    fn forgeries(&mut self, expected: AuthVerdict, forge: impl Fn(&mut Rng, &mut SuspCmdAuth)) {
        for _ in 0..FRAMES {
            let mut forged = self.authentic();
            forge(&mut self.rng, &mut forged);
            assert_eq!(self.verifier.verify(&forged), expected);
            let next = self.authentic();
            assert_eq!(self.verifier.verify(&next), AuthVerdict::Accepted);
        }
        assert_eq!(count(&self.verifier, expected), FRAMES as u64);
        assert_eq!(count(&self.verifier, AuthVerdict::Accepted), FRAMES as u64);
    }
}

fn mac_of(cmd: &mut SuspCmdAuth) -> &mut [u8] {
    let len = cmd.bytes().len();
    &mut cmd.bytes_mut()[len - MAC_LEN..]
}

#[test]
fn authentic_commands_are_all_accepted_and_frames_lost_between_them_do_not_matter() {
    let mut bench = Bench::new(1);
    for i in 0..FRAMES {
        let cmd = bench.authentic();
        // Every seventh frame lost on the way: the freshness still rebuilds.
        if i % 7 != 3 {
            assert_eq!(bench.verifier.verify(&cmd), AuthVerdict::Accepted);
        }
    }
    // Then a gap of 30,000 frames (a minute at 500 Hz), within the 32,767 window.
    for _ in 0..30_000 {
        bench.authentic();
    }
    let after_gap = bench.authentic();
    assert_eq!(bench.verifier.verify(&after_gap), AuthVerdict::Accepted);
    let accepted = count(&bench.verifier, AuthVerdict::Accepted);
    assert_eq!(accepted, (FRAMES - FRAMES.div_ceil(7) + 1) as u64);
    assert_eq!(bench.verifier.counts().iter().sum::<u64>(), accepted);
}

#[test]
fn a_random_authenticator_is_refused() {
    Bench::new(2).forgeries(AuthVerdict::BadMac, |rng, cmd| {
        let real: [u8; MAC_LEN] = mac_of(cmd).try_into().unwrap();
        let mut fake = (rng.next() as u32).to_le_bytes();
        if fake == real {
            fake[0] ^= 1;
        }
        mac_of(cmd).copy_from_slice(&fake);
    });
}

#[test]
fn a_flipped_bit_anywhere_before_the_authenticator_is_refused() {
    Bench::new(3).forgeries(AuthVerdict::BadMac, |rng, cmd| {
        let bits = 8 * (SuspCmdAuth::LEN - MAC_LEN) as u64;
        let bit = (rng.next() % bits) as usize;
        cmd.bytes_mut()[bit / 8] ^= 1 << (bit % 8);
    });
}

#[test]
fn a_frame_sealed_for_another_data_id_is_refused() {
    Bench::new(4).forgeries(AuthVerdict::BadMac, |rng, cmd| {
        let key = CommandKey::new(KEY);
        let wrong_id = SuspCmdAuth::SPEC.data_id ^ (1 + (rng.next() % 0xFFFF) as u16);
        // The freshness the frame was signed with: the trip is 1, and the message counters of
        // this test stay below 2^16, so the wire bits are the whole message counter.
        let bytes = *cmd.bytes();
        let fv = (1u64 << 32) | u64::from(u16::from_le_bytes([bytes[10], bytes[11]]));
        let right = key.authenticator(SuspCmdAuth::SPEC.data_id, &bytes[..10], Some(fv));
        assert_eq!(right[..], bytes[12..]);
        let tag = key.authenticator(wrong_id, &bytes[..10], Some(fv));
        mac_of(cmd).copy_from_slice(&tag);
    });
}

#[test]
fn a_frame_sealed_with_another_key_is_refused() {
    let mut bench = Bench::new(5);
    let mut attacker = CommandSigner::new(CommandKey::new(*b"not-the-real-key"), 1);
    let mut attacker_e2e = E2eSender::new();
    for _ in 0..FRAMES {
        let forged = command(&mut bench.rng, &mut attacker_e2e, &mut attacker);
        assert_eq!(bench.verifier.verify(&forged), AuthVerdict::BadMac);
        let next = bench.authentic();
        assert_eq!(bench.verifier.verify(&next), AuthVerdict::Accepted);
    }
    assert_eq!(count(&bench.verifier, AuthVerdict::BadMac), FRAMES as u64);
}

#[test]
fn a_replayed_frame_is_refused_as_a_replay() {
    let mut bench = Bench::new(6);
    let mut recorded = Vec::new();
    for i in 0..FRAMES {
        let cmd = bench.authentic();
        assert_eq!(bench.verifier.verify(&cmd), AuthVerdict::Accepted);
        // At once, and some frames later (within the 1,024-frame replay memory).
        assert_eq!(bench.verifier.verify(&cmd), AuthVerdict::Replay);
        recorded.push(cmd);
        if i >= 500 {
            assert_eq!(
                bench.verifier.verify(&recorded[i - 500]),
                AuthVerdict::Replay
            );
        }
    }
    assert_eq!(
        count(&bench.verifier, AuthVerdict::Replay),
        (2 * FRAMES - 500) as u64
    );
    // Older than the replay memory: refused all the same, as stale.
    assert_eq!(
        bench.verifier.verify(&recorded[0]),
        AuthVerdict::StaleFreshness
    );
}

#[test]
fn reordered_frames_are_refused_as_stale() {
    let mut bench = Bench::new(7);
    for _ in 0..FRAMES {
        let first = bench.authentic();
        let second = bench.authentic();
        assert_eq!(bench.verifier.verify(&second), AuthVerdict::Accepted);
        assert_eq!(bench.verifier.verify(&first), AuthVerdict::StaleFreshness);
    }
    assert_eq!(
        count(&bench.verifier, AuthVerdict::StaleFreshness),
        FRAMES as u64
    );
    assert_eq!(count(&bench.verifier, AuthVerdict::Accepted), FRAMES as u64);
}

#[test]
fn commands_before_the_first_resynchronisation_are_refused() {
    let mut signer = CommandSigner::new(CommandKey::new(KEY), 1);
    let mut verifier = CommandVerifier::new(CommandKey::new(KEY), 0);
    let (mut rng, mut e2e) = (Rng(8), E2eSender::new());
    assert!(!verifier.synchronised());
    for _ in 0..100 {
        let cmd = command(&mut rng, &mut e2e, &mut signer);
        assert_eq!(verifier.verify(&cmd), AuthVerdict::Unsynchronised);
    }
    synced(&mut signer, &mut verifier, 99);
    assert!(verifier.synchronised());
    let cmd = command(&mut rng, &mut e2e, &mut signer);
    assert_eq!(verifier.verify(&cmd), AuthVerdict::Accepted);
}

#[test]
fn resynchronisation_takes_only_the_answer_to_the_outstanding_request() {
    let mut signer = CommandSigner::new(CommandKey::new(KEY), 1);
    let mut verifier = CommandVerifier::new(CommandKey::new(KEY), 0);
    let old = signer.answer(&verifier.request_sync(1)).unwrap();
    let current = signer.answer(&verifier.request_sync(2)).unwrap();
    assert_eq!(verifier.accept_sync(&old), Err(AuthVerdict::Replay));
    let mut forged = current;
    forged.bytes_mut()[9] ^= 0x10; // the trip counter
    assert_eq!(verifier.accept_sync(&forged), Err(AuthVerdict::BadMac));
    assert!(verifier.accept_sync(&current).is_ok());
    // A request not sealed with the key gets no answer.
    let mut stranger = CommandVerifier::new(CommandKey::new(*b"not-the-real-key"), 0);
    assert!(signer.answer(&stranger.request_sync(3)).is_err());
}

#[test]
fn after_both_sides_restart_frames_of_the_earlier_trip_are_refused() {
    let dir = std::env::temp_dir().join(format!("secoc-restart-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let sender_state = StateFile::new(dir.join("suspd.fv"));
    let receiver_state = StateFile::new(dir.join("actuators.fv"));
    let _ = std::fs::remove_file(sender_state.path());
    let _ = std::fs::remove_file(receiver_state.path());
    let (mut rng, mut e2e) = (Rng(9), E2eSender::new());

    // First run of both.
    let trip = sender_state.begin_trip().unwrap();
    assert_eq!(trip, 1);
    let mut signer = CommandSigner::new(CommandKey::new(KEY), trip);
    let mut verifier = CommandVerifier::new(CommandKey::new(KEY), 0);
    synced(&mut signer, &mut verifier, 10);
    let recorded: Vec<SuspCmdAuth> = (0..FRAMES)
        .map(|_| command(&mut rng, &mut e2e, &mut signer))
        .collect();
    for cmd in &recorded {
        assert_eq!(verifier.verify(cmd), AuthVerdict::Accepted);
    }
    let old_response = signer.answer(&verifier.request_sync(11)).unwrap();
    let latest = verifier.latest().unwrap();
    receiver_state
        .save(suspension_dbc::secoc::FreshnessState {
            trip: (latest >> 32) as u32,
            message: latest as u32,
        })
        .unwrap();

    // Both restart: a new trip, a receiver whose floor is what it accepted before.
    let trip = sender_state.begin_trip().unwrap();
    assert_eq!(trip, 2);
    let mut signer = CommandSigner::new(CommandKey::new(KEY), trip);
    let floor = receiver_state.load().unwrap().unwrap().value();
    let mut verifier = CommandVerifier::new(CommandKey::new(KEY), floor);
    let request = verifier.request_sync(12);
    // The recorded answer of the earlier run does not resynchronise it.
    assert_eq!(
        verifier.accept_sync(&old_response),
        Err(AuthVerdict::Replay)
    );
    verifier
        .accept_sync(&signer.answer(&request).unwrap())
        .unwrap();
    for cmd in &recorded {
        assert_ne!(verifier.verify(cmd), AuthVerdict::Accepted);
    }
    // They fail their MAC in the new trip's window, and verify at the freshness the floor
    // (the first run's end) rebuilds them to: replays (the old response was one too).
    assert_eq!(count(&verifier, AuthVerdict::Replay), FRAMES as u64 + 1);
    assert_eq!(count(&verifier, AuthVerdict::BadMac), 0);
    let fresh = command(&mut rng, &mut e2e, &mut signer);
    assert_eq!(verifier.verify(&fresh), AuthVerdict::Accepted);
    // A recorded frame altered is still a bad MAC, not a replay.
    let mut altered = recorded[7];
    altered.bytes_mut()[2] ^= 0x01;
    assert_eq!(verifier.verify(&altered), AuthVerdict::BadMac);

    // A sender rolled back to the first trip (its state file restored) is refused.
    let mut rolled_back = CommandSigner::new(CommandKey::new(KEY), 1);
    let mut verifier = CommandVerifier::new(CommandKey::new(KEY), floor);
    let request = verifier.request_sync(13);
    assert_eq!(
        verifier.accept_sync(&rolled_back.answer(&request).unwrap()),
        Err(AuthVerdict::StaleFreshness)
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_corrupt_state_file_is_refused_and_left_as_it_is() {
    let dir = std::env::temp_dir().join(format!("secoc-corrupt-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let state = StateFile::new(dir.join("suspd.fv"));
    let _ = std::fs::remove_file(state.path());
    state.begin_trip().unwrap();
    let mut bytes = std::fs::read(state.path()).unwrap();
    bytes[10] ^= 0x01;
    std::fs::write(state.path(), &bytes).unwrap();
    let error = state.begin_trip().unwrap_err().to_string();
    assert!(
        error.contains("corrupt") && !error.contains('\n'),
        "{error}"
    );
    assert_eq!(std::fs::read(state.path()).unwrap(), bytes);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_resynchronisation_takes_the_command_still_on_its_way_and_never_moves_the_window_back() {
    let mut signer = CommandSigner::new(CommandKey::new(KEY), 1);
    let mut verifier = CommandVerifier::new(CommandKey::new(KEY), 0);
    let (mut rng, mut e2e) = (Rng(11), E2eSender::new());
    synced(&mut signer, &mut verifier, 1);
    let first = command(&mut rng, &mut e2e, &mut signer);
    assert_eq!(verifier.verify(&first), AuthVerdict::Accepted);
    // A command sent, then a request answered before the command arrives.
    let in_flight = command(&mut rng, &mut e2e, &mut signer);
    synced(&mut signer, &mut verifier, 2);
    assert_eq!(verifier.verify(&in_flight), AuthVerdict::Accepted);
    // Answered again with nothing new sent: the window stays, and what it took stays taken.
    synced(&mut signer, &mut verifier, 3);
    assert_eq!(verifier.verify(&in_flight), AuthVerdict::Replay);
    assert_eq!(verifier.verify(&first), AuthVerdict::Replay);
}
