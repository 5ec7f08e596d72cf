//! Fault injection, sans-IO: a lossy link that drops, duplicates, delays and
//! reorders datagrams by a seeded random draw, and the per-drone fault settings.

use std::collections::VecDeque;
use std::time::{Duration, Instant};

use crate::rng::Rng;

/// Impairments of one direction of a link.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct LinkFaults {
    /// Probability that a datagram is lost.
    pub loss: f64,
    /// Probability that a datagram arrives twice.
    pub duplicate: f64,
    /// Probability that a datagram is held back behind the next ones.
    pub reorder: f64,
    /// Extra one-way delay for every datagram.
    pub delay: Duration,
}

/// Every fault a simulated drone can be given.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Faults {
    pub navdata: LinkFaults,
    pub at: LinkFaults,
    /// Probability that a navdata packet goes out with a wrong checksum.
    pub corrupt_checksum: f64,
    /// Video frames are not sent (the connection stays open).
    pub video_stall: bool,
}

/// Datagrams in flight through an impaired link.
#[derive(Debug)]
pub struct FaultyLink {
    queue: VecDeque<(Instant, Vec<u8>)>,
    rng: Rng,
    /// Datagrams dropped so far.
    pub lost: u64,
}

/// How long a reordered datagram is held back.
const REORDER_HOLD: Duration = Duration::from_millis(20);

impl FaultyLink {
    pub fn new(seed: u64) -> Self {
        Self {
            queue: VecDeque::new(),
            rng: Rng::new(seed),
            lost: 0,
        }
    }

    /// Sends a datagram into the link at `now`.
    pub fn push(&mut self, now: Instant, faults: &LinkFaults, datagram: Vec<u8>) {
        if self.rng.chance(faults.loss) {
            self.lost += 1;
            return;
        }
        let mut at = now + faults.delay;
        if self.rng.chance(faults.reorder) {
            at += REORDER_HOLD;
        }
        if self.rng.chance(faults.duplicate) {
            self.insert(at, datagram.clone());
        }
        self.insert(at, datagram);
    }

    fn insert(&mut self, at: Instant, datagram: Vec<u8>) {
        // Keep delivery order by time; equal times keep their sending order.
        let index = self
            .queue
            .iter()
            .rposition(|(t, _)| *t <= at)
            .map_or(0, |i| i + 1);
        self.queue.insert(index, (at, datagram));
    }

    /// The next datagram due by `now`.
    pub fn pop_due(&mut self, now: Instant) -> Option<Vec<u8>> {
        if self.queue.front().is_some_and(|(t, _)| *t <= now) {
            self.queue.pop_front().map(|(_, d)| d)
        } else {
            None
        }
    }

    pub fn is_empty(&self) -> bool {
        self.queue.is_empty()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn deliver(link: &mut FaultyLink, until: Instant) -> Vec<u8> {
        std::iter::from_fn(|| link.pop_due(until))
            .map(|d| d[0])
            .collect()
    }

    #[test]
    fn a_clean_link_delivers_in_order_at_once() {
        let now = Instant::now();
        let mut link = FaultyLink::new(1);
        for i in 0..5 {
            link.push(now, &LinkFaults::default(), vec![i]);
        }
        assert_eq!(deliver(&mut link, now), [0, 1, 2, 3, 4]);
    }

    #[test]
    fn delay_holds_datagrams_back() {
        let now = Instant::now();
        let mut link = FaultyLink::new(1);
        let faults = LinkFaults {
            delay: Duration::from_millis(50),
            ..LinkFaults::default()
        };
        link.push(now, &faults, vec![1]);
        assert!(link.pop_due(now + Duration::from_millis(49)).is_none());
        assert_eq!(link.pop_due(now + Duration::from_millis(50)), Some(vec![1]));
    }

    #[test]
    fn loss_duplication_and_reordering_happen_at_their_rates() {
        let now = Instant::now();
        let mut link = FaultyLink::new(7);
        let lossy = LinkFaults {
            loss: 0.3,
            ..LinkFaults::default()
        };
        for i in 0..1000u32 {
            link.push(now, &lossy, vec![i as u8]);
        }
        assert!((250..350).contains(&link.lost), "{}", link.lost);
        let mut link = FaultyLink::new(7);
        let dup = LinkFaults {
            duplicate: 1.0,
            ..LinkFaults::default()
        };
        link.push(now, &dup, vec![9]);
        assert_eq!(deliver(&mut link, now), [9, 9]);
        let mut link = FaultyLink::new(7);
        let mut t = now;
        for i in 0..200u8 {
            let faults = LinkFaults {
                reorder: if i == 10 { 1.0 } else { 0.0 },
                ..LinkFaults::default()
            };
            link.push(t, &faults, vec![i]);
            t += Duration::from_millis(5);
        }
        let order = deliver(&mut link, t + Duration::from_secs(1));
        let pos = order.iter().position(|&b| b == 10).unwrap();
        assert!(pos > 10, "datagram 10 overtaken: at {pos}");
        assert_eq!(order.len(), 200);
    }
}
