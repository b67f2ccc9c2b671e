//! The receiving side (the actuators): every authenticated command is accepted only if its
//! authenticator verifies at a freshness value above the newest accepted one.
//!
//! Verdicts, in the order they are decided:
//! - no freshness window yet (start, before a valid SECOC_SYNC_RESPONSE): UNSYNCHRONISED;
//! - the authenticator fails at the freshness rebuilt from the frame's 16 bits: BAD_MAC
//!   (forged, altered, another key or data id, or older than 32,767 commands so its freshness
//!   cannot be rebuilt), unless it verifies at the value rebuilt from the end of the previous
//!   run (the floor, from an earlier trip): REPLAY, a frame recorded before a restart;
//! - it verifies at a value above the newest accepted: ACCEPTED;
//! - at a value accepted before (the newest or one of the 1,024 before it): REPLAY;
//! - at an older value never accepted (reordered, late, or beyond the replay memory): STALE.
//!
//! A plain COMMAND frame while SecOC is on is UNAUTHENTICATED. Responses to the receiver's
//! resynchronisation requests are counted by the same kinds when refused: BAD_MAC, REPLAY
//! (not the nonce of the outstanding request), STALE (a freshness below the newest accepted,
//! or below the floor persisted by the previous run: a rolled-back sender).

use crate::e2e::E2eSender;
use crate::secoc::freshness::reconstruct;
use crate::secoc::key::CommandKey;
use crate::secoc::seal::{carried_freshness, seal, verifies};
use crate::{AuthVerdict, SecocSyncRequest, SecocSyncResponse, SuspCmdAuth};

/// Freshness values remembered below the newest accepted, for telling a replay.
const REPLAY_MEMORY: u64 = 1024;

/// Counts by verdict, indexed by [`AuthVerdict::index`].
pub type VerdictCounts = [u64; AuthVerdict::ALL.len()];

/// The receiver's freshness window and counters.
#[derive(Debug)]
pub struct CommandVerifier {
    key: CommandKey,
    latest: Option<u64>,
    accepted: [u64; (REPLAY_MEMORY / 64) as usize],
    floor: u64,
    pending_nonce: Option<u64>,
    counts: VerdictCounts,
    requests: E2eSender,
}

impl CommandVerifier {
    /// A receiver without a window; `floor` is the newest freshness value a previous run
    /// accepted (0 for none): no resynchronisation may go below it.
    pub fn new(key: CommandKey, floor: u64) -> Self {
        Self {
            key,
            latest: None,
            accepted: [0; (REPLAY_MEMORY / 64) as usize],
            floor,
            pending_nonce: None,
            counts: [0; AuthVerdict::ALL.len()],
            requests: E2eSender::new(),
        }
    }

    /// The newest freshness value accepted (what to persist), if synchronised.
    pub const fn latest(&self) -> Option<u64> {
        self.latest
    }

    /// Counts by verdict since start.
    pub const fn counts(&self) -> &VerdictCounts {
        &self.counts
    }

    /// Whether the receiver has a window. Without one it asks for it; with one, the caller
    /// asks again when no command has been accepted for a while (the sender restarted into a
    /// new trip, say). Refusals alone never trigger it: an attacker sends those at will.
    pub const fn synchronised(&self) -> bool {
        self.latest.is_some()
    }

    fn count(&mut self, verdict: AuthVerdict) -> AuthVerdict {
        self.counts[verdict.index()] += 1;
        verdict
    }

    fn slot(fv: u64) -> (usize, u64) {
        let bit = fv % REPLAY_MEMORY;
        ((bit / 64) as usize, 1u64 << (bit % 64))
    }

    fn was_accepted(&self, fv: u64) -> bool {
        let (word, mask) = Self::slot(fv);
        self.accepted.get(word).is_some_and(|w| w & mask != 0)
    }

    fn remember(&mut self, from_exclusive: u64, to: u64) {
        if to - from_exclusive >= REPLAY_MEMORY {
            self.accepted = [0; (REPLAY_MEMORY / 64) as usize];
        } else {
            for skipped in from_exclusive + 1..to {
                let (word, mask) = Self::slot(skipped);
                if let Some(w) = self.accepted.get_mut(word) {
                    *w &= !mask;
                }
            }
        }
        let (word, mask) = Self::slot(to);
        if let Some(w) = self.accepted.get_mut(word) {
            *w |= mask;
        }
    }

    /// Whether a command that failed its MAC in this window verifies at the freshness the
    /// previous run's end (the floor) rebuilds it to: one recorded in an earlier trip, within
    /// 32,767 commands of that run's last accepted (those sent after it too). One CMAC more
    /// per bad frame, once a previous run left a floor.
    fn recorded_in_the_previous_run(&self, command: &SuspCmdAuth) -> bool {
        if self.floor == 0 {
            return false;
        }
        let spec = SuspCmdAuth::SPEC;
        let earlier = reconstruct(self.floor, carried_freshness(spec, command.bytes()));
        // Below the window: its trip is the floor's, before the window's.
        self.latest.is_some_and(|latest| earlier < latest)
            && verifies(&self.key, spec, command.bytes(), Some(earlier))
    }

    /// The verdict on an authenticated command (its E2E and ranges are the caller's
    /// checks); only ACCEPTED may be acted on.
    pub fn verify(&mut self, command: &SuspCmdAuth) -> AuthVerdict {
        let Some(latest) = self.latest else {
            return self.count(AuthVerdict::Unsynchronised);
        };
        let spec = SuspCmdAuth::SPEC;
        let fv = reconstruct(latest, carried_freshness(spec, command.bytes()));
        let verdict = if !verifies(&self.key, spec, command.bytes(), Some(fv)) {
            if self.recorded_in_the_previous_run(command) {
                AuthVerdict::Replay
            } else {
                AuthVerdict::BadMac
            }
        } else if fv > latest {
            self.remember(latest, fv);
            self.latest = Some(fv);
            AuthVerdict::Accepted
        } else if latest - fv < REPLAY_MEMORY && self.was_accepted(fv) {
            AuthVerdict::Replay
        } else {
            AuthVerdict::StaleFreshness
        };
        self.count(verdict)
    }

    /// Counts a plain COMMAND frame received while SecOC is on.
    pub fn unauthenticated(&mut self) -> AuthVerdict {
        self.count(AuthVerdict::Unauthenticated)
    }

    /// A sealed request carrying `nonce` (48 random bits, from [`super::fresh_nonce`]);
    /// the answer must echo it.
    pub fn request_sync(&mut self, nonce: u64) -> SecocSyncRequest {
        let nonce = nonce & 0xFFFF_FFFF_FFFF;
        self.pending_nonce = Some(nonce);
        let mut request = SecocSyncRequest::new();
        let spec = SecocSyncRequest::SPEC;
        for (name, raw) in [
            ("SYNC_NONCE_LOW", nonce & 0xFFFF_FFFF),
            ("SYNC_NONCE_HIGH", nonce >> 32),
        ] {
            if let Some(signal) = spec.signal(name) {
                signal.set_raw_unchecked(request.bytes_mut(), raw as i64);
            }
        }
        self.requests.protect(spec, request.bytes_mut());
        seal(&self.key, spec, request.bytes_mut(), None);
        request
    }

    /// Takes a response (its E2E checked by the caller). The sender's freshness value is
    /// that of its last command sent, which may still be on its way: the window opens just
    /// below it, so that command is taken when it comes. The window never moves back, and
    /// what it accepted stays remembered: a response at or below it changes nothing. Returns
    /// the newest value now accepted or announced (persist it).
    pub fn accept_sync(&mut self, response: &SecocSyncResponse) -> Result<u64, AuthVerdict> {
        let spec = SecocSyncResponse::SPEC;
        if !verifies(&self.key, spec, response.bytes(), None) {
            return Err(self.count(AuthVerdict::BadMac));
        }
        let nonce =
            (response.sync_nonce_high_raw() as u64) << 32 | response.sync_nonce_low_raw() as u64;
        if self.pending_nonce != Some(nonce) {
            return Err(self.count(AuthVerdict::Replay));
        }
        let fv = crate::secoc::freshness::freshness(
            response.trip_counter_raw() as u32,
            response.message_counter_raw() as u32,
        );
        if fv < self.floor || self.latest.is_some_and(|latest| fv < latest) {
            return Err(self.count(AuthVerdict::StaleFreshness));
        }
        self.pending_nonce = None;
        let opened = fv.saturating_sub(1);
        match self.latest {
            Some(latest) if opened <= latest => {}
            _ => {
                self.accepted = [0; (REPLAY_MEMORY / 64) as usize];
                self.latest = Some(opened);
            }
        }
        Ok(fv)
    }
}
