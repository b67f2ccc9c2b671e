//! An attacker between suspd and the actuators, for the SecOC tests: it passes suspd's
//! frames on and, after each authenticated command, sends attacks: a copy with a random
//! authenticator or one flipped bit, the next command sealed for another data id or with
//! another key, the command again (a replay), the command held back until after the next
//! one (reordered), or the command as plain COMMAND frames (unauthenticated). It follows the
//! freshness value from the sync responses it overhears, as a bus node would.

use canbus::CanFrame;
use suspension_dbc::e2e::E2eSender;
use suspension_dbc::secoc::freshness::{freshness, reconstruct};
use suspension_dbc::secoc::seal::{carried_freshness, seal};
use suspension_dbc::secoc::{CommandKey, MAC_LEN};
use suspension_dbc::{AuthVerdict, Message, SuspCmdAuth, SuspCmdCorners, SuspCmdSeat};

/// The attacks, in the order they take turns.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Attack {
    /// The command with a random authenticator.
    RandomMac,
    /// The command with one bit flipped before its authenticator.
    FlippedBit,
    /// The next command, sealed with the real key for another data id.
    WrongDataId,
    /// The next command, sealed with another key.
    WrongKey,
    /// The command sent again.
    Replay,
    /// The command held back and delivered after the next one.
    Reorder,
    /// The command's values as plain SUSP_CMD_CORNERS and SUSP_CMD_SEAT frames.
    Unauthenticated,
}

impl Attack {
    /// Every attack.
    pub const ALL: [Attack; 7] = [
        Attack::RandomMac,
        Attack::FlippedBit,
        Attack::WrongDataId,
        Attack::WrongKey,
        Attack::Replay,
        Attack::Reorder,
        Attack::Unauthenticated,
    ];

    /// The verdict the actuators must give each of its frames.
    pub const fn expected(self) -> AuthVerdict {
        match self {
            Attack::RandomMac | Attack::FlippedBit | Attack::WrongDataId | Attack::WrongKey => {
                AuthVerdict::BadMac
            }
            Attack::Replay => AuthVerdict::Replay,
            Attack::Reorder => AuthVerdict::StaleFreshness,
            Attack::Unauthenticated => AuthVerdict::Unauthenticated,
        }
    }
}

/// The attacker's state and what it sent.
#[derive(Debug)]
pub struct Attacker {
    rng: u64,
    key: CommandKey,
    stranger: CommandKey,
    latest: Option<u64>,
    held: Option<CanFrame>,
    turn: usize,
    plain_corners: E2eSender,
    plain_seat: E2eSender,
    /// Attack frames sent, by [`Attack::ALL`] index.
    pub sent: [u64; 7],
    /// Sync responses passed on or overheard, before the attack too: one that answers a
    /// request the actuators have since replaced is refused as a replay.
    pub responses: u64,
    /// Commands passed on untouched before the attack started: accepted, unsynchronised
    /// (before the actuators' first window), or sent before the emulator listened.
    pub passed: u64,
    /// Authentic commands passed on (held ones included).
    pub authentic: u64,
    all_at_once: bool,
    hold: bool,
    /// Every attack frame in the order sent, with its attack, when recording.
    forged: Option<Vec<(CanFrame, Attack)>>,
}

/// The attack frames the actuators read, found in their log.
#[derive(Debug, Default, PartialEq, Eq)]
pub struct ReadBack {
    /// Frames read, by the verdict each must have (labelled as [`Attacker::expected_refusals`]).
    pub refusals: std::collections::BTreeMap<String, u64>,
    /// Attack frames sent but never read: the last ones, sent after the actuators' last read.
    pub unread: u64,
    /// The first of them.
    pub first_unread: Option<CanFrame>,
}

impl Attacker {
    /// An attacker who knows the real key (for the other data id) and holds another.
    pub fn new(key: [u8; 16], seed: u64) -> Self {
        Self {
            rng: seed,
            key: CommandKey::new(key),
            stranger: CommandKey::new(*b"not-the-real-key"),
            latest: None,
            held: None,
            turn: 0,
            plain_corners: E2eSender::new(),
            plain_seat: E2eSender::new(),
            sent: [0; 7],
            responses: 0,
            passed: 0,
            authentic: 0,
            all_at_once: false,
            hold: true,
            forged: None,
        }
    }

    /// Keeps every attack frame sent, for [`Attacker::read_back`].
    pub fn recording(mut self) -> Self {
        self.forged = Some(Vec::new());
        self
    }

    /// Never holds a command back: on a broadcast bus an attacker cannot keep a frame from
    /// the actuators, so the commands pass at once and only the copy attacks follow.
    pub fn without_reordering(mut self) -> Self {
        self.hold = false;
        self
    }

    /// Every other command held back, and every copy attack after each of the others: seven
    /// kinds in two commands, so a short real-time run meets each often (a held command's
    /// own copies would be taken as it, or load the bus for nothing).
    pub fn all_at_once(mut self) -> Self {
        self.all_at_once = true;
        self
    }

    fn random(&mut self) -> u64 {
        self.rng = self.rng.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.rng;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Attack frames sent, of one attack.
    pub fn sent_of(&self, attack: Attack) -> u64 {
        let i = Attack::ALL.iter().position(|a| *a == attack).unwrap_or(0);
        self.sent[i]
    }

    /// The frames to deliver to the actuators for one frame from suspd, in order.
    pub fn relay(&mut self, frame: &CanFrame) -> Vec<CanFrame> {
        match Message::from_frame(frame) {
            Ok(Message::SecocSyncResponse(_)) => {
                self.observe(frame);
                vec![*frame]
            }
            Ok(Message::SuspCmdAuth(command)) => self.attack(frame, command),
            _ => vec![*frame],
        }
    }

    /// Follows the freshness value from one frame of suspd's without attacking it (before
    /// the attack starts: the actuators' first window may still be being opened).
    pub fn observe(&mut self, frame: &CanFrame) {
        match Message::from_frame(frame) {
            Ok(Message::SecocSyncResponse(r)) => {
                self.responses += 1;
                self.latest = Some(freshness(
                    r.trip_counter_raw() as u32,
                    r.message_counter_raw() as u32,
                ));
            }
            Ok(Message::SuspCmdAuth(command)) => {
                self.passed += 1;
                if let Some(latest) = self.latest {
                    let carried = carried_freshness(SuspCmdAuth::SPEC, command.bytes());
                    self.latest = Some(reconstruct(latest, carried));
                }
            }
            _ => {}
        }
    }

    fn attack(&mut self, frame: &CanFrame, command: SuspCmdAuth) -> Vec<CanFrame> {
        let spec = SuspCmdAuth::SPEC;
        let Some(latest) = self.latest else {
            return vec![*frame];
        };
        let fv = reconstruct(latest, carried_freshness(spec, command.bytes()));
        self.latest = Some(fv);
        self.authentic += 1;
        let turn = self.turn;
        self.turn += 1;
        // One attack a command in turn, or (all at once) every other command held back and
        // every copy attack on each of the others.
        let attacks: Vec<Attack> = if self.all_at_once {
            let hold = self.hold && turn % 2 == 1;
            Attack::ALL
                .into_iter()
                .filter(|a| (*a == Attack::Reorder) == hold)
                .collect()
        } else {
            let attack = Attack::ALL[turn % Attack::ALL.len()];
            if attack == Attack::Reorder && !self.hold {
                vec![Attack::Replay]
            } else {
                vec![attack]
            }
        };
        let held = self.held.take();
        let mut out = Vec::with_capacity(10);
        if attacks.contains(&Attack::Reorder) {
            self.held = Some(*frame);
            self.count(Attack::Reorder, 1);
        } else {
            out.push(*frame);
        }
        if let Some(older) = held {
            out.push(older);
        }
        for attack in attacks {
            let forged = self.forge(attack, frame, command, fv);
            self.count(attack, forged.len() as u64);
            if let Some(record) = self.forged.as_mut() {
                record.extend(forged.iter().map(|f| (*f, attack)));
            }
            out.extend(forged);
        }
        out
    }

    fn count(&mut self, attack: Attack, frames: u64) {
        let index = Attack::ALL.iter().position(|a| *a == attack).unwrap_or(0);
        self.sent[index] += frames;
    }

    /// The frames of one copy attack on a command of freshness `fv`.
    fn forge(
        &mut self,
        attack: Attack,
        frame: &CanFrame,
        command: SuspCmdAuth,
        fv: u64,
    ) -> Vec<CanFrame> {
        let spec = SuspCmdAuth::SPEC;
        let mut forged = command;
        let bytes = forged.bytes_mut();
        match attack {
            Attack::RandomMac => {
                let real: [u8; MAC_LEN] = bytes[SuspCmdAuth::LEN - MAC_LEN..]
                    .try_into()
                    .unwrap_or([0; MAC_LEN]);
                let mut fake = (self.random() as u32).to_le_bytes();
                if fake == real {
                    fake[0] ^= 1;
                }
                bytes[SuspCmdAuth::LEN - MAC_LEN..].copy_from_slice(&fake);
                vec![forged.to_frame()]
            }
            Attack::FlippedBit => {
                let bit = (self.random() % (8 * (SuspCmdAuth::LEN - MAC_LEN) as u64)) as usize;
                bytes[bit / 8] ^= 1 << (bit % 8);
                vec![forged.to_frame()]
            }
            Attack::WrongDataId | Attack::WrongKey => {
                // The next freshness value: were the seal right, it would be accepted.
                let (key, data_id) = if attack == Attack::WrongKey {
                    (&self.stranger, spec.data_id)
                } else {
                    (&self.key, spec.data_id ^ 0x0F0F)
                };
                let authentic = usize::from(spec.secured.map_or(0, |s| s.authentic_len));
                seal(key, spec, bytes, Some(fv + 1));
                let tag = key.authenticator(data_id, &bytes[..authentic], Some(fv + 1));
                bytes[SuspCmdAuth::LEN - MAC_LEN..].copy_from_slice(&tag);
                vec![forged.to_frame()]
            }
            Attack::Replay => vec![*frame],
            Attack::Reorder => Vec::new(),
            Attack::Unauthenticated => {
                let mut corners = SuspCmdCorners::new();
                corners.set_cmd_mode_value(suspension_dbc::CmdMode::Force);
                corners.set_cmd_force_fl_saturating(command.auth_force_fl().unwrap_or(0.0));
                self.plain_corners
                    .protect(SuspCmdCorners::SPEC, corners.bytes_mut());
                let mut seat = SuspCmdSeat::new();
                seat.set_cmd_force_seat_saturating(command.auth_force_seat());
                self.plain_seat.protect(SuspCmdSeat::SPEC, seat.bytes_mut());
                vec![corners.to_frame(), seat.to_frame()]
            }
        }
    }

    /// What the actuators must have refused of what this attacker sent, by kind, labelled as
    /// the report labels them (`bad_mac`, `replay`, `stale_freshness`, `unauthenticated`):
    /// each attack frame as its kind; a command still held back never arrived.
    pub fn expected_refusals(&self) -> std::collections::BTreeMap<String, u64> {
        let label = |v: AuthVerdict| v.as_str().replace('-', "_");
        let mut refusals = std::collections::BTreeMap::new();
        for (i, attack) in Attack::ALL.iter().enumerate() {
            let mut sent = self.sent[i];
            if *attack == Attack::Reorder && self.held.is_some() {
                sent -= 1;
            }
            *refusals.entry(label(attack.expected())).or_insert(0) += sent;
        }
        refusals
    }

    /// The attack frames among `read`, the frames the actuators read (the reordering
    /// attack aside, which is not recorded), found by content, not by order: the bus may
    /// deliver a command to the actuators after the attacks the attacker sent on overhearing
    /// it (in the VM, each CPU queues its own senders' frames). A replay is a copy of an
    /// authentic command: of each command's copies read, all but one were replays.
    pub fn read_back(&self, read: impl IntoIterator<Item = CanFrame>) -> ReadBack {
        use std::collections::HashMap;
        let label = |v: AuthVerdict| v.as_str().replace('-', "_");
        let forged = self.forged.as_deref().unwrap_or(&[]);
        let mut copies: HashMap<CanFrame, u64> = forged.iter().map(|(f, _)| (*f, 0)).collect();
        for frame in read {
            if let Some(n) = copies.get_mut(&frame) {
                *n += 1;
            }
        }
        // One authentic copy of each replayed command is not an attack frame.
        for (frame, attack) in forged {
            if *attack == Attack::Replay {
                if let Some(n) = copies.get_mut(frame) {
                    *n = n.saturating_sub(1);
                }
            }
        }
        let mut back = ReadBack::default();
        for attack in Attack::ALL {
            back.refusals.insert(label(attack.expected()), 0);
        }
        for (frame, attack) in forged {
            match copies.get_mut(frame) {
                Some(n) if *n > 0 => {
                    *n -= 1;
                    *back.refusals.entry(label(attack.expected())).or_insert(0) += 1;
                }
                _ => {
                    back.unread += 1;
                    back.first_unread = back.first_unread.or(Some(*frame));
                }
            }
        }
        back
    }

    /// Authentic commands it passed on in their order: each must be accepted.
    pub fn delivered_in_order(&self) -> u64 {
        self.authentic - self.sent_of(Attack::Reorder)
    }

    /// The frame still held back for reordering, delivered (refused as stale) at the end.
    pub fn release(&mut self) -> Option<CanFrame> {
        self.held.take()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use suspension_dbc::secoc::{CommandSigner, CommandVerifier};

    const KEY: [u8; 16] = *b"attacker-testkey";

    /// What the actuators read from an attacker who overheard a sync response and then
    /// `commands` authentic commands: each command, then its attack frames.
    fn bus(commands: usize) -> (Attacker, Vec<CanFrame>) {
        let mut signer = CommandSigner::new(CommandKey::new(KEY), 1);
        let mut verifier = CommandVerifier::new(CommandKey::new(KEY), 0);
        let response = signer.answer(&verifier.request_sync(7)).unwrap();
        let mut attacker = Attacker::new(KEY, 1)
            .all_at_once()
            .without_reordering()
            .recording();
        let mut read = attacker.relay(&response.to_frame());
        for i in 0..commands {
            let mut command = SuspCmdAuth::new();
            command.set_auth_force_seat_saturating(i as f64);
            signer.sign(&mut command).unwrap();
            read.extend(attacker.relay(&command.to_frame()));
        }
        (attacker, read)
    }

    #[test]
    fn every_attack_frame_read_is_found_with_its_kind() {
        let (attacker, read) = bus(20);
        let back = attacker.read_back(read);
        assert_eq!(back.unread, 0);
        assert_eq!(back.refusals, attacker.expected_refusals());
        assert_eq!(back.refusals["replay"], 20);
        assert_eq!(back.refusals["bad_mac"], 80);
        assert_eq!(back.refusals["unauthenticated"], 40);
        assert_eq!(attacker.responses, 1);
    }

    #[test]
    fn frames_never_read_are_counted_wherever_they_were_lost() {
        let (attacker, mut read) = bus(20);
        // The last 10 frames: the last command and its 7 attack frames, and the plain
        // frames of the one before.
        read.truncate(read.len() - 10);
        let back = attacker.read_back(read.iter().copied());
        assert_eq!(back.unread, 9);
        assert_eq!(back.refusals["bad_mac"], 76);
        assert_eq!(back.refusals["replay"], 19);
        assert_eq!(back.refusals["unauthenticated"], 36);
        // The first command's random MAC lost: one frame, the rest still found.
        read.remove(2);
        let back = attacker.read_back(read);
        assert_eq!(back.unread, 10);
        assert_eq!(back.refusals["bad_mac"], 75);
    }

    #[test]
    fn a_command_read_after_its_own_attacks_leaves_the_count_as_it_was() {
        let (attacker, mut read) = bus(20);
        // The second command (after the response and the first command's 8 frames) moved
        // behind its 7 attack frames: its replay is then read first.
        let command = read.remove(9);
        read.insert(16, command);
        let back = attacker.read_back(read);
        assert_eq!(back.unread, 0);
        assert_eq!(back.refusals, attacker.expected_refusals());
    }
}
