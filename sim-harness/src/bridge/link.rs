//! One direction of the virtual bridge's wire, with injected faults: latency, jitter, loss,
//! duplication and reordering. Items are released in order of their release time, so a held-back
//! (reordered) datagram arrives after later ones — with its original sequence number, as on a
//! real network. Jitter alone never reorders: a wire's queue is first in, first out, so an item
//! is never released before one offered earlier (except a reordered or duplicated one, which are
//! the faults that reorder). Without that, two datagrams of one channel offered close together —
//! the bridge catching up after a late tick — swapped now and then, and the runner's (correct)
//! refusal of the older one was counted against injected faults that did not cause it.

use crate::rng::SplitMix64;
use serde::Serialize;

/// Faults of one direction. All zero: a perfect wire.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct LinkFaults {
    /// Added to every item [ms].
    pub latency_ms: f64,
    /// Uniform extra delay in [0, jitter] [ms], first in first out (it does not reorder).
    pub jitter_ms: f64,
    /// Probability an item is dropped.
    pub loss: f64,
    /// Probability an item is sent twice (the copy 0.5 ms later).
    pub duplicate: f64,
    /// Probability an item is held back by `reorder_ms` more, so later items overtake it.
    pub reorder: f64,
    /// How long a reordered item is held back [ms] (default 5: two bridge ticks).
    pub reorder_ms: f64,
}

impl LinkFaults {
    pub fn validate(&self, name: &str) -> Result<(), String> {
        let ms_ok = |v: f64| v.is_finite() && (0.0..=1000.0).contains(&v);
        let p_ok = |v: f64| v.is_finite() && (0.0..=1.0).contains(&v);
        if !(ms_ok(self.latency_ms) && ms_ok(self.jitter_ms) && ms_ok(self.reorder_ms)) {
            return Err(format!(
                "{name}: latency, jitter and reorder delay must be in [0, 1000] ms"
            ));
        }
        if !(p_ok(self.loss) && p_ok(self.duplicate) && p_ok(self.reorder)) {
            return Err(format!(
                "{name}: loss, duplicate and reorder must be probabilities in [0, 1]"
            ));
        }
        Ok(())
    }
}

/// What a link did.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
pub struct LinkStats {
    pub offered: u64,
    pub dropped: u64,
    pub duplicated: u64,
    pub reordered: u64,
    pub delivered: u64,
}

/// A delay line with faults; time is seconds on the bridge's clock.
pub struct Link<T> {
    faults: LinkFaults,
    rng: SplitMix64,
    /// (release time, arrival order, item).
    queue: Vec<(f64, u64, T)>,
    order: u64,
    /// The latest release time of an in-order item: the next in-order item is not released
    /// before it (jitter does not reorder).
    fifo_at: f64,
    stats: LinkStats,
}

impl<T: Clone> Link<T> {
    pub fn new(faults: LinkFaults, seed: u64) -> Self {
        Link {
            faults,
            rng: SplitMix64::new(seed),
            queue: Vec::new(),
            order: 0,
            fifo_at: f64::NEG_INFINITY,
            stats: LinkStats::default(),
        }
    }

    fn push(&mut self, at: f64, item: T) {
        self.queue.push((at, self.order, item));
        self.order += 1;
    }

    /// Offers `item` at time `now` [s].
    pub fn send(&mut self, now: f64, item: T) {
        self.stats.offered += 1;
        let f = self.faults;
        if f.loss > 0.0 && self.rng.uniform() < f.loss {
            self.stats.dropped += 1;
            return;
        }
        let mut at = now + (f.latency_ms + f.jitter_ms * self.rng.uniform()) / 1000.0;
        if f.reorder > 0.0 && self.rng.uniform() < f.reorder {
            at += f.reorder_ms / 1000.0;
            self.stats.reordered += 1;
        } else {
            at = at.max(self.fifo_at);
            self.fifo_at = at;
        }
        if f.duplicate > 0.0 && self.rng.uniform() < f.duplicate {
            self.stats.duplicated += 1;
            self.push(at + 0.5 / 1000.0, item.clone());
        }
        self.push(at, item);
    }

    /// The items due at `now`, in release order (ties in arrival order).
    pub fn due(&mut self, now: f64) -> Vec<T> {
        if self.queue.iter().all(|(at, _, _)| *at > now) {
            return Vec::new();
        }
        let (mut ready, wait): (Vec<_>, Vec<_>) =
            self.queue.drain(..).partition(|(at, _, _)| *at <= now);
        self.queue = wait;
        ready.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        self.stats.delivered += ready.len() as u64;
        ready.into_iter().map(|(_, _, x)| x).collect()
    }

    pub fn stats(&self) -> LinkStats {
        self.stats
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_clean_link_delivers_everything_at_once_in_order() {
        let mut l = Link::new(LinkFaults::default(), 1);
        for k in 0..5 {
            l.send(0.0, k);
        }
        assert_eq!(l.due(0.0), vec![0, 1, 2, 3, 4]);
        assert_eq!(l.stats().delivered, 5);
    }

    #[test]
    fn latency_holds_items_back_and_reordering_lets_later_ones_overtake() {
        let f = LinkFaults {
            latency_ms: 3.0,
            reorder: 1.0,
            reorder_ms: 5.0,
            ..LinkFaults::default()
        };
        let mut l = Link::new(f, 1);
        l.send(0.000, "a");
        assert!(l.due(0.007).is_empty(), "3 + 5 ms");
        assert_eq!(l.due(0.008), vec!["a"]);
        let mut m = Link::new(
            LinkFaults {
                reorder: 0.5,
                reorder_ms: 5.0,
                ..LinkFaults::default()
            },
            7,
        );
        for k in 0..200 {
            m.send(k as f64 * 0.002, k);
        }
        let out = m.due(10.0);
        assert_eq!(out.len(), 200);
        assert!(
            out.windows(2).any(|w| w[1] < w[0]),
            "some arrive out of order"
        );
        assert!((70..130).contains(&m.stats().reordered));
    }

    /// Items offered 0.1 ms apart (the bridge catching up after a late tick) with 1 ms of
    /// jitter: without reordering faults they come out in the order offered.
    #[test]
    fn jitter_delays_but_does_not_reorder() {
        let f = LinkFaults {
            latency_ms: 1.0,
            jitter_ms: 1.0,
            ..LinkFaults::default()
        };
        let mut l = Link::new(f, 5);
        for k in 0..1000 {
            l.send(k as f64 * 0.0001, k);
        }
        let mut out = l.due(0.0015);
        assert!(out.len() < 1000, "held back by latency and jitter");
        out.extend(l.due(1.0));
        assert_eq!(out.len(), 1000);
        assert!(out.windows(2).all(|w| w[0] < w[1]), "in order");
    }

    #[test]
    fn loss_and_duplication_happen_at_their_rates() {
        let f = LinkFaults {
            loss: 0.2,
            duplicate: 0.1,
            ..LinkFaults::default()
        };
        let mut l = Link::new(f, 3);
        for k in 0..10_000 {
            l.send(0.0, k);
        }
        let s = l.stats();
        assert!((1800..2200).contains(&s.dropped), "{s:?}");
        assert!((650..950).contains(&s.duplicated), "{s:?}");
        assert_eq!(l.due(1.0).len() as u64, 10_000 - s.dropped + s.duplicated);
    }

    #[test]
    fn bad_settings_are_refused() {
        let bad = LinkFaults {
            loss: 1.5,
            ..LinkFaults::default()
        };
        assert!(bad.validate("state").unwrap_err().contains("probabilities"));
        let bad = LinkFaults {
            latency_ms: f64::NAN,
            ..LinkFaults::default()
        };
        assert!(bad.validate("state").is_err());
    }
}
