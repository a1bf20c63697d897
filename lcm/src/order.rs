//! Keeps a subscriber from going back in time: LCM's sequence number is one counter per
//! publishing instance that only grows (wrapping at 2³²), so a datagram whose number is not newer
//! than the last one accepted from the same source is a duplicate or arrived out of order, and a
//! consumer of "the latest state" must drop it. `no_std`, no allocation.

/// How far back (in messages) a sequence number may jump before it is read as the publisher
/// having restarted (its counter starts at 0 again) rather than as a stale datagram. 2¹⁶ is
/// ~44 s of a 500 Hz bridge's three channels: far more than any reordering, far less than 2³¹.
pub const RESTART_GAP: u32 = 1 << 16;

/// A source with no message accepted for this long [µs] is taken to have restarted: its next
/// message is accepted whatever its number (a bridge restarted on the same port within
/// [`RESTART_GAP`] messages would otherwise be refused until its new counter passed the old one).
pub const RESTART_SILENCE_US: i64 = 500_000;

/// Accepts only messages newer than the last accepted one from the same source.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct NewestOnly<S> {
    /// (source, sequence number, receive time [µs]) of the last accepted message.
    last: Option<(S, u32, i64)>,
    dropped: u64,
}

impl<S: PartialEq + Copy> NewestOnly<S> {
    pub const fn new() -> Self {
        NewestOnly {
            last: None,
            dropped: 0,
        }
    }

    /// True if the message from `source` with `seqno`, received at `now_us`, should be used.
    /// A new source (another process, e.g. a restarted bridge on a new port) is always
    /// accepted, and so is a jump back by more than [`RESTART_GAP`] or a message after
    /// [`RESTART_SILENCE_US`] of silence (a restart that reused the port).
    pub fn accept(&mut self, source: S, seqno: u32, now_us: i64) -> bool {
        let ok = match self.last {
            Some((s, last, at)) if s == source => {
                let ahead = seqno.wrapping_sub(last);
                // ahead in 1..2³¹: newer; 0: duplicate; otherwise behind by 2³² − ahead.
                (ahead != 0 && ahead < 1 << 31)
                    || last.wrapping_sub(seqno) > RESTART_GAP
                    || now_us.saturating_sub(at) >= RESTART_SILENCE_US
            }
            _ => true,
        };
        if ok {
            self.last = Some((source, seqno, now_us));
        } else {
            self.dropped += 1;
        }
        ok
    }

    /// Messages refused so far.
    pub fn dropped(&self) -> u64 {
        self.dropped
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn newer_passes_duplicates_and_late_arrivals_do_not() {
        let mut f = NewestOnly::new();
        assert!(f.accept(1u8, 10, 0));
        assert!(f.accept(1, 13, 10));
        assert!(!f.accept(1, 13, 20), "duplicate");
        assert!(!f.accept(1, 11, 30), "arrived after a newer one");
        assert!(f.accept(1, 14, 40));
        assert_eq!(f.dropped(), 2);
    }

    #[test]
    fn the_counter_wraps() {
        let mut f = NewestOnly::new();
        assert!(f.accept(0u8, u32::MAX - 1, 0));
        assert!(f.accept(0, 2, 1), "2 follows 2³² − 2 across the wrap");
        assert!(!f.accept(0, u32::MAX, 2), "and 2³² − 1 is now older");
    }

    #[test]
    fn a_restarted_publisher_is_followed() {
        let mut f = NewestOnly::new();
        assert!(f.accept(7u16, 900_000, 0));
        assert!(f.accept(8, 0, 1), "new source port");
        assert!(f.accept(8, 1, 2));
        let mut g = NewestOnly::new();
        assert!(g.accept(7u16, 900_000, 0));
        assert!(
            g.accept(7, 0, 1),
            "same port, counter back at 0: a restart, not a stale datagram"
        );
        // A restart on the same port only a few hundred messages after the old counter: refused
        // while the stream is live, accepted once the source has been silent for 0.5 s.
        let mut h = NewestOnly::new();
        assert!(h.accept(7u16, 500, 0));
        assert!(!h.accept(7, 3, 1_000));
        assert!(!h.accept(7, 4, 499_999));
        assert!(h.accept(7, 5, 500_000));
        assert!(h.accept(7, 6, 500_100));
    }
}
