//! Bounded-memory reassembly of LC03 fragments.
//!
//! Memory is fixed by [`ReassemblyLimits`]: at most `max_concurrent` partial messages, each at
//! most `max_message_size` bytes, each dropped after `timeout`. Unlike liblcm, fragments that
//! arrive before fragment 0 are kept (reordering does not lose the message); once fragment 0
//! names a channel nobody wants (camera traffic on the shared group), the message is dropped and
//! its later fragments are skipped without being copied.

use crate::datagram::{Fragment, MAX_CHANNEL_LEN};
use std::time::{Duration, Instant};

/// Upper bound on fragments per message (the bitmap size); liblcm needs 17 for 1 MiB.
pub const MAX_FRAGMENTS: usize = 1024;
/// How many recently dropped messages are remembered so their other fragments are skipped.
const IGNORED_MEMORY: usize = 16;

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ReassemblyLimits {
    pub max_message_size: usize,
    pub max_concurrent: usize,
    pub timeout: Duration,
}

impl Default for ReassemblyLimits {
    /// 4 MiB covers the Go1's camera messages (278 kB); 4 partial messages; 250 ms, far longer
    /// than a burst of fragments takes on a LAN and short enough to free slots after a loss.
    fn default() -> Self {
        ReassemblyLimits {
            max_message_size: 4 << 20,
            max_concurrent: 4,
            timeout: Duration::from_millis(250),
        }
    }
}

/// What happened to fragments, for `doctor` and tests.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct ReassemblyStats {
    pub completed: u64,
    pub duplicates: u64,
    /// Fragments that disagree with the message they claim to belong to.
    pub inconsistent: u64,
    pub too_large: u64,
    /// Partial messages dropped because their time ran out.
    pub timed_out: u64,
    /// Partial messages dropped to make room for a newer one.
    pub evicted: u64,
    /// Messages dropped because their channel is not wanted.
    pub unwanted: u64,
}

struct Slot<K> {
    in_use: bool,
    source: Option<K>,
    seqno: u32,
    msg_size: u32,
    fragments_in_msg: u16,
    channel: Option<heapless_str::Name>,
    data: Vec<u8>,
    have: [u64; MAX_FRAGMENTS / 64],
    fragments_seen: u16,
    bytes_seen: u64,
    started: Instant,
}

/// A tiny fixed-capacity channel-name holder (no allocation per message).
mod heapless_str {
    use super::MAX_CHANNEL_LEN;
    #[derive(Clone, Copy)]
    pub struct Name {
        len: u8,
        bytes: [u8; MAX_CHANNEL_LEN],
    }
    impl Name {
        pub fn new(s: &str) -> Option<Name> {
            let b = s.as_bytes();
            if b.len() > MAX_CHANNEL_LEN {
                return None;
            }
            let mut bytes = [0u8; MAX_CHANNEL_LEN];
            bytes[..b.len()].copy_from_slice(b);
            Some(Name {
                len: b.len() as u8,
                bytes,
            })
        }
        pub fn as_str(&self) -> &str {
            // Built from a &str, so always valid UTF-8.
            core::str::from_utf8(&self.bytes[..self.len as usize]).unwrap_or("")
        }
    }
}

/// A completed message, borrowed from the reassembler until the next call.
#[derive(Debug, PartialEq, Eq)]
pub struct Completed<'a> {
    pub seqno: u32,
    pub channel: &'a str,
    pub payload: &'a [u8],
}

/// Reassembles messages keyed by (source, seqno); `K` is the sender's address.
pub struct Reassembler<K> {
    limits: ReassemblyLimits,
    slots: Vec<Slot<K>>,
    ignored: [Option<(K, u32)>; IGNORED_MEMORY],
    ignored_next: usize,
    stats: ReassemblyStats,
    last_completed: Option<usize>,
}

impl<K: Copy + Eq> Reassembler<K> {
    pub fn new(limits: ReassemblyLimits) -> Self {
        let now = Instant::now();
        let slots = (0..limits.max_concurrent.max(1))
            .map(|_| Slot {
                in_use: false,
                source: None,
                seqno: 0,
                msg_size: 0,
                fragments_in_msg: 0,
                channel: None,
                data: Vec::new(),
                have: [0; MAX_FRAGMENTS / 64],
                fragments_seen: 0,
                bytes_seen: 0,
                started: now,
            })
            .collect();
        Reassembler {
            limits,
            slots,
            ignored: [None; IGNORED_MEMORY],
            ignored_next: 0,
            stats: ReassemblyStats::default(),
            last_completed: None,
        }
    }

    pub fn stats(&self) -> ReassemblyStats {
        self.stats
    }

    pub fn limits(&self) -> ReassemblyLimits {
        self.limits
    }

    /// Partial messages currently held.
    pub fn pending(&self) -> usize {
        self.slots.iter().filter(|s| s.in_use).count()
    }

    /// Bytes currently reserved for partial messages (bounded by the limits).
    pub fn reserved_bytes(&self) -> usize {
        self.slots.iter().map(|s| s.data.capacity()).sum()
    }

    fn ignore(&mut self, source: K, seqno: u32) {
        self.ignored[self.ignored_next] = Some((source, seqno));
        self.ignored_next = (self.ignored_next + 1) % IGNORED_MEMORY;
    }

    fn is_ignored(&self, source: K, seqno: u32) -> bool {
        self.ignored.contains(&Some((source, seqno)))
    }

    /// Drops partial messages older than the timeout.
    pub fn expire(&mut self, now: Instant) {
        for slot in self.slots.iter_mut().filter(|s| s.in_use) {
            if now.saturating_duration_since(slot.started) > self.limits.timeout {
                slot.in_use = false;
                self.stats.timed_out += 1;
            }
        }
    }

    /// Adds one fragment. `wanted` says whether a channel is subscribed. Returns the message when
    /// this fragment completes it.
    pub fn push(
        &mut self,
        source: K,
        frag: &Fragment<'_>,
        now: Instant,
        wanted: impl Fn(&str) -> bool,
    ) -> Option<Completed<'_>> {
        self.expire(now);
        if self.is_ignored(source, frag.seqno) {
            return None;
        }
        if frag.msg_size as usize > self.limits.max_message_size
            || frag.fragments_in_msg as usize > MAX_FRAGMENTS
        {
            self.stats.too_large += 1;
            self.ignore(source, frag.seqno);
            return None;
        }
        if let Some(channel) = frag.channel {
            if !wanted(channel) {
                self.stats.unwanted += 1;
                if let Some(i) = self.find(source, frag.seqno) {
                    self.slots[i].in_use = false;
                }
                self.ignore(source, frag.seqno);
                return None;
            }
        }
        let index = match self.find(source, frag.seqno) {
            Some(i) => i,
            None => self.allocate(source, frag, now),
        };
        let slot = &mut self.slots[index];
        if slot.msg_size != frag.msg_size || slot.fragments_in_msg != frag.fragments_in_msg {
            self.stats.inconsistent += 1;
            return None;
        }
        let no = frag.fragment_no as usize;
        let (word, bit) = (no / 64, 1u64 << (no % 64));
        if slot.have[word] & bit != 0 {
            self.stats.duplicates += 1;
            return None;
        }
        let start = frag.offset as usize;
        let end = start + frag.data.len();
        let Some(dst) = slot.data.get_mut(start..end) else {
            self.stats.inconsistent += 1;
            return None;
        };
        dst.copy_from_slice(frag.data);
        slot.have[word] |= bit;
        slot.fragments_seen += 1;
        slot.bytes_seen += frag.data.len() as u64;
        if let Some(channel) = frag.channel {
            slot.channel = heapless_str::Name::new(channel);
        }
        if slot.fragments_seen < slot.fragments_in_msg {
            return None;
        }
        slot.in_use = false;
        if slot.bytes_seen != u64::from(slot.msg_size) || slot.channel.is_none() {
            // Every fragment arrived but they do not tile the message: garbage.
            self.stats.inconsistent += 1;
            return None;
        }
        self.stats.completed += 1;
        self.last_completed = Some(index);
        let slot = &self.slots[index];
        Some(Completed {
            seqno: slot.seqno,
            channel: slot.channel.as_ref().map(|c| c.as_str()).unwrap_or(""),
            payload: &slot.data,
        })
    }

    /// The message most recently returned by `push`, while its slot has not been reused.
    pub fn last_completed(&self) -> Option<(u32, &str, &[u8])> {
        let slot = self.slots.get(self.last_completed?)?;
        let channel = slot.channel.as_ref()?.as_str();
        Some((slot.seqno, channel, &slot.data))
    }

    fn find(&self, source: K, seqno: u32) -> Option<usize> {
        self.slots
            .iter()
            .position(|s| s.in_use && s.source == Some(source) && s.seqno == seqno)
    }

    /// A free slot, or the oldest one evicted.
    fn allocate(&mut self, source: K, frag: &Fragment<'_>, now: Instant) -> usize {
        let index = match self.slots.iter().position(|s| !s.in_use) {
            Some(i) => i,
            None => {
                self.stats.evicted += 1;
                self.slots
                    .iter()
                    .enumerate()
                    .min_by_key(|(_, s)| s.started)
                    .map(|(i, _)| i)
                    .unwrap_or(0)
            }
        };
        if self.last_completed == Some(index) {
            self.last_completed = None;
        }
        let slot = &mut self.slots[index];
        slot.in_use = true;
        slot.source = Some(source);
        slot.seqno = frag.seqno;
        slot.msg_size = frag.msg_size;
        slot.fragments_in_msg = frag.fragments_in_msg;
        slot.channel = None;
        // `resize` alone grows amortized: a slot that held 40 kB and now needs 50 kB would
        // reserve 80 kB, past `max_message_size`, and the bound in the module doc would be a lie
        // (fuzzing found it). Reserve exactly what this message needs instead.
        slot.data.clear();
        slot.data.reserve_exact(frag.msg_size as usize);
        slot.data.resize(frag.msg_size as usize, 0);
        slot.have = [0; MAX_FRAGMENTS / 64];
        slot.fragments_seen = 0;
        slot.bytes_seen = 0;
        slot.started = now;
        index
    }
}
