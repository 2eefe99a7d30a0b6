//! The clutch pedal: one bit of a CAN frame, as a foot switch wired to a CAN I/O module
//! reports it (a CiA 401 module sends its digital inputs, object 0x6000, in a TPDO on
//! change and on its event timer). Pure: the cycle hands it every received frame and the
//! time, and applies what it returns.
//!
//! A pedal that falls silent is not trusted: once no frame came for `timeout_ns` the
//! clutch is engaged (every pair holds, the slaves stay where they are), whatever it
//! last reported, until it reports again. Engaged is the state that moves nothing.

use crate::drive::CanFrame;

/// Where the pedal's state is in which frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PedalInput {
    /// 11-bit identifier of the frame that carries the pedal (<= 0x7FF).
    pub can_id: u16,
    /// Data byte (0..=7) holding the bit.
    pub byte: u8,
    /// Bit in that byte, 0 = least significant.
    pub bit: u8,
    /// The bit's value while the pedal is pressed (`true`: a closing contact reads 1).
    pub pressed_when_set: bool,
    /// Longest accepted gap between two of its frames, ns (> 0).
    pub timeout_ns: u64,
}

impl PedalInput {
    /// The pedal's state in `frame`: `None` when the frame is another one, or too short
    /// to hold the byte (a malformed frame changes nothing).
    pub fn decode(&self, frame: &CanFrame) -> Option<bool> {
        if frame.id() != u32::from(self.can_id) {
            return None;
        }
        let byte = *frame.data().get(usize::from(self.byte))?;
        let set = byte >> self.bit & 1 != 0;
        Some(set == self.pressed_when_set)
    }
}

/// What changed at the pedal, for the cycle to apply and report.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PedalChange {
    /// Pressed (`true`) or released, as reported.
    Pressed(bool),
    /// No frame for the timeout: the clutch is engaged until the pedal reports again.
    Silent,
}

/// The pedal's last report and when it came.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PedalTracker {
    input: PedalInput,
    /// Last reported state; `None` before the first frame and while silent.
    pressed: Option<bool>,
    last_seen_ns: u64,
    silent: bool,
    /// A reported change not yet returned by `poll`.
    pending: Option<PedalChange>,
}

impl PedalTracker {
    /// Waiting for the pedal's first frame from `now_ns` on (it is silent after the
    /// timeout without one).
    pub fn new(input: PedalInput, now_ns: u64) -> Self {
        Self {
            input,
            pressed: None,
            last_seen_ns: now_ns,
            silent: false,
            pending: None,
        }
    }

    /// Takes a received frame at `now_ns`; true when it was the pedal's (then it is
    /// consumed). A change of state is returned by the next [`poll`](Self::poll).
    pub fn observe(&mut self, frame: &CanFrame, now_ns: u64) -> bool {
        let Some(pressed) = self.input.decode(frame) else {
            return false;
        };
        self.last_seen_ns = now_ns;
        if self.silent || self.pressed != Some(pressed) {
            self.pending = Some(PedalChange::Pressed(pressed));
        }
        self.silent = false;
        self.pressed = Some(pressed);
        true
    }

    /// Once per cycle, after the cycle's frames: the latest reported change, or
    /// [`PedalChange::Silent`] when the timeout has just passed without a frame (once).
    /// Real-time safe.
    pub fn poll(&mut self, now_ns: u64) -> Option<PedalChange> {
        if let Some(change) = self.pending.take() {
            return Some(change);
        }
        if self.silent || now_ns.saturating_sub(self.last_seen_ns) <= self.input.timeout_ns {
            return None;
        }
        self.silent = true;
        self.pressed = None;
        Some(PedalChange::Silent)
    }

    /// Whether the clutch should be engaged now: the pedal pressed, or silent. Before
    /// its first report (within the timeout), `None`: nothing to apply yet.
    pub fn clutch_engaged(&self) -> Option<bool> {
        if self.silent {
            Some(true)
        } else {
            self.pressed
        }
    }

    /// True while the pedal is silent.
    pub fn silent(&self) -> bool {
        self.silent
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MS: u64 = 1_000_000;

    fn input() -> PedalInput {
        // A CiA 401 module at node 10: TPDO1 0x18A, inputs 1-8 in byte 0; the pedal on
        // input 3 (bit 2), a normally open contact.
        PedalInput {
            can_id: 0x18A,
            byte: 0,
            bit: 2,
            pressed_when_set: true,
            timeout_ns: 200 * MS,
        }
    }

    fn frame(id: u32, data: &[u8]) -> CanFrame {
        CanFrame::new(id, data).unwrap()
    }

    #[test]
    fn decodes_its_bit_of_its_frame_only() {
        let p = input();
        assert_eq!(p.decode(&frame(0x18A, &[0b0000_0100])), Some(true));
        assert_eq!(p.decode(&frame(0x18A, &[0b1111_1011])), Some(false));
        assert_eq!(p.decode(&frame(0x18B, &[0xFF])), None, "another frame");
        assert_eq!(p.decode(&frame(0x18A, &[])), None, "too short");
        let inverted = PedalInput {
            pressed_when_set: false,
            byte: 1,
            bit: 7,
            ..p
        };
        assert_eq!(inverted.decode(&frame(0x18A, &[0xFF, 0x7F])), Some(true));
        assert_eq!(inverted.decode(&frame(0x18A, &[0x00, 0x80])), Some(false));
    }

    #[test]
    fn reports_changes_and_engages_the_clutch_when_silent() {
        let mut t = PedalTracker::new(input(), 0);
        assert_eq!(t.clutch_engaged(), None, "no report yet");
        assert_eq!(t.poll(150 * MS), None, "within the timeout");
        let pressed = frame(0x18A, &[0x04]);
        let released = frame(0x18A, &[0x00]);
        assert!(t.observe(&released, 160 * MS));
        assert_eq!(t.poll(160 * MS), Some(PedalChange::Pressed(false)));
        assert!(t.observe(&released, 170 * MS));
        assert_eq!(t.poll(170 * MS), None, "no change");
        assert!(
            !t.observe(&frame(0x200, &[0x04]), 171 * MS),
            "not its frame"
        );
        // Two changes within one cycle: the latest counts.
        assert!(t.observe(&pressed, 180 * MS));
        assert!(t.observe(&released, 181 * MS));
        assert!(t.observe(&pressed, 182 * MS));
        assert_eq!(t.poll(182 * MS), Some(PedalChange::Pressed(true)));
        assert_eq!(t.clutch_engaged(), Some(true));
        assert!(t.observe(&released, 190 * MS));
        assert_eq!(t.poll(190 * MS), Some(PedalChange::Pressed(false)));
        assert_eq!(t.clutch_engaged(), Some(false));
        // 200 ms after the last frame it is still fine; a moment later it is silent, once.
        assert_eq!(t.poll(390 * MS), None);
        assert_eq!(t.poll(391 * MS), Some(PedalChange::Silent));
        assert_eq!(t.poll(900 * MS), None, "reported once");
        assert!(t.silent());
        assert_eq!(t.clutch_engaged(), Some(true), "silent engages the clutch");
        // Back: its report applies again, even if it is the same as before.
        assert!(t.observe(&released, 950 * MS));
        assert_eq!(t.poll(950 * MS), Some(PedalChange::Pressed(false)));
        assert_eq!(t.clutch_engaged(), Some(false));
    }

    #[test]
    fn a_pedal_that_never_reports_goes_silent_after_the_timeout() {
        let mut t = PedalTracker::new(input(), 5 * MS);
        assert_eq!(t.poll(205 * MS), None);
        assert_eq!(t.poll(206 * MS), Some(PedalChange::Silent));
        assert_eq!(t.clutch_engaged(), Some(true));
    }
}
