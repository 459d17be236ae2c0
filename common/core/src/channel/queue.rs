//! Stages 4 and 5 of the pipeline ([`super::pipeline`]): the messages between the stages
//! (`Msg` before departure, `Flight` on its way) and the delivery `Queue`, whose
//! kind is the [`Order`] setting: a `fifo` queue keeps the departure order, a `reorder`
//! heap lets a message with a shorter delay overtake. [`super::Impairment::poll`] empties it.

use std::cmp::Ordering;
use std::collections::{BinaryHeap, VecDeque};

use super::config::Order;

/// A message between push and departure.
#[derive(Debug)]
pub(super) struct Msg<T> {
    pub(super) seq: u64,
    pub(super) sent_ns: u64,
    /// When it reached the channel (its push); never delivered before.
    pub(super) arrived_ns: u64,
    /// Pushed while the link was down (an outage): dropped when it departs.
    pub(super) cut: bool,
    /// The delay segment in force when it was pushed.
    pub(super) segment: usize,
    pub(super) payload: T,
}

/// A message on its way, ordered for the reorder heap (earliest first).
#[derive(Debug)]
pub(super) struct Flight<T> {
    pub(super) deliver_ns: u64,
    pub(super) seq: u64,
    /// Departure counter, so equal (deliver, seq) pairs still pop deterministically.
    pub(super) tie: u64,
    pub(super) sent_ns: u64,
    /// Index of the delay segment the message was pushed in.
    pub(super) segment: usize,
    pub(super) payload: T,
}

impl<T> Flight<T> {
    fn key(&self) -> (u64, u64, u64) {
        (self.deliver_ns, self.seq, self.tie)
    }
}

impl<T> PartialEq for Flight<T> {
    fn eq(&self, other: &Self) -> bool {
        self.key() == other.key()
    }
}

impl<T> Eq for Flight<T> {}

impl<T> PartialOrd for Flight<T> {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}

impl<T> Ord for Flight<T> {
    // Reversed so that `BinaryHeap` (a max-heap) pops the earliest delivery.
    fn cmp(&self, other: &Self) -> Ordering {
        other.key().cmp(&self.key())
    }
}

#[derive(Debug)]
pub(super) enum Queue<T> {
    /// Non-decreasing `deliver_ns` by construction.
    Fifo(VecDeque<Flight<T>>),
    Reorder(BinaryHeap<Flight<T>>),
}

impl<T> Queue<T> {
    /// An empty queue of the kind `order` asks for.
    pub(super) fn new(order: Order) -> Self {
        match order {
            Order::Fifo => Queue::Fifo(VecDeque::new()),
            Order::Reorder => Queue::Reorder(BinaryHeap::new()),
        }
    }

    pub(super) fn len(&self) -> usize {
        match self {
            Queue::Fifo(q) => q.len(),
            Queue::Reorder(h) => h.len(),
        }
    }

    pub(super) fn next_ns(&self) -> Option<u64> {
        match self {
            Queue::Fifo(q) => q.front().map(|f| f.deliver_ns),
            Queue::Reorder(h) => h.peek().map(|f| f.deliver_ns),
        }
    }

    pub(super) fn pop_due(&mut self, now_ns: u64) -> Option<Flight<T>> {
        if self.next_ns()? > now_ns {
            return None;
        }
        match self {
            Queue::Fifo(q) => q.pop_front(),
            Queue::Reorder(h) => h.pop(),
        }
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]

    use super::*;
    use crate::rng::Rng;

    type Key = (u64, u64, u64);

    fn flight(deliver_ns: u64, seq: u64, tie: u64) -> Flight<u64> {
        Flight {
            deliver_ns,
            seq,
            tie,
            sent_ns: 0,
            segment: 0,
            payload: tie,
        }
    }

    fn key(f: &Flight<u64>) -> Key {
        (f.deliver_ns, f.seq, f.tie)
    }

    /// Queues a flight the way the pipeline does (the queue has no push of its own).
    fn push(q: &mut Queue<u64>, f: Flight<u64>) {
        match q {
            Queue::Fifo(d) => d.push_back(f),
            Queue::Reorder(h) => h.push(f),
        }
    }

    fn drain(q: &mut Queue<u64>, now_ns: u64) -> Vec<Key> {
        std::iter::from_fn(|| q.pop_due(now_ns).map(|f| key(&f))).collect()
    }

    #[test]
    fn a_new_queue_is_of_the_kind_asked_for_and_empty() {
        for order in [Order::Fifo, Order::Reorder] {
            let mut q: Queue<u64> = Queue::new(order);
            match (&q, order) {
                (Queue::Fifo(_), Order::Fifo) | (Queue::Reorder(_), Order::Reorder) => {}
                _ => panic!("{order:?} made {q:?}"),
            }
            assert_eq!(q.len(), 0);
            assert_eq!(q.next_ns(), None);
            assert!(q.pop_due(u64::MAX).is_none());
        }
    }

    /// Earliest delivery first, then the lower seq, then the lower departure counter;
    /// as `Ord` the earliest is the greatest (for the max-heap). Equality is the key only.
    #[test]
    fn flight_order_is_delivery_then_seq_then_tie() {
        assert!(flight(1, 9, 9) > flight(2, 0, 0));
        assert!(flight(5, 1, 9) > flight(5, 2, 0));
        assert!(flight(5, 1, 3) > flight(5, 1, 4));
        let mut other = flight(5, 1, 3);
        other.sent_ns = 77;
        other.segment = 4;
        other.payload = 1000;
        assert_eq!(flight(5, 1, 3), other);
        assert_eq!(flight(5, 1, 3).cmp(&other), Ordering::Equal);
        // Sorting by the order, greatest first, gives ascending keys.
        let mut rng = Rng::new(1);
        let mut fs: Vec<Flight<u64>> = (0..500)
            .map(|t| flight(rng.next_u64() % 8, rng.next_u64() % 4, t))
            .collect();
        let mut keys: Vec<Key> = fs.iter().map(key).collect();
        keys.sort_unstable();
        fs.sort_by(|a, b| b.cmp(a));
        assert_eq!(fs.iter().map(key).collect::<Vec<_>>(), keys);
    }

    #[test]
    fn pop_due_returns_nothing_before_its_time() {
        for order in [Order::Fifo, Order::Reorder] {
            let mut q = Queue::new(order);
            push(&mut q, flight(100, 0, 0));
            push(&mut q, flight(250, 1, 1));
            for now in [0, 50, 99] {
                assert!(q.pop_due(now).is_none(), "{order:?} at {now}");
            }
            assert_eq!((q.len(), q.next_ns()), (2, Some(100)));
            assert_eq!(drain(&mut q, 249), vec![(100, 0, 0)], "{order:?}");
            assert_eq!((q.len(), q.next_ns()), (1, Some(250)));
            assert_eq!(drain(&mut q, 250), vec![(250, 1, 1)], "{order:?}");
            assert_eq!((q.len(), q.next_ns()), (0, None));
        }
    }

    /// A fifo queue keeps the order messages were queued in: none overtakes, even one
    /// due earlier than the message ahead of it (the pipeline never queues such, since
    /// fifo deliveries are non-decreasing by construction, but the queue does not rely
    /// on it to keep the order).
    #[test]
    fn fifo_never_lets_a_later_message_overtake() {
        let mut rng = Rng::new(2);
        let mut q = Queue::new(Order::Fifo);
        let mut t = 0;
        let mut queued = Vec::new();
        for tie in 0..2000 {
            t += rng.next_u64() % 3; // many equal delivery times
            let f = flight(t, rng.next_u64() % 1000, tie);
            queued.push(key(&f));
            push(&mut q, f);
        }
        let mut popped = Vec::new();
        let mut now = 0;
        while q.len() > 0 {
            now += 7;
            let got = drain(&mut q, now);
            assert!(got.iter().all(|k| k.0 <= now));
            assert!(q.next_ns().is_none_or(|n| n > now));
            popped.extend(got);
        }
        assert_eq!(popped, queued);

        // The front, not yet due, holds back one queued behind it that is due.
        let mut q = Queue::new(Order::Fifo);
        push(&mut q, flight(500, 0, 0));
        push(&mut q, flight(100, 1, 1));
        assert!(q.pop_due(400).is_none());
        assert_eq!(drain(&mut q, 500), vec![(500, 0, 0), (100, 1, 1)]);
    }

    /// A reorder queue delivers by delivery time, ties by seq, then by departure counter,
    /// whatever order the flights came in.
    #[test]
    fn reorder_delivers_by_time_then_seq_then_tie() {
        let mut rng = Rng::new(3);
        let mut q = Queue::new(Order::Reorder);
        let mut keys = Vec::new();
        for tie in 0..3000 {
            let f = flight(rng.next_u64() % 200, rng.next_u64() % 5, tie);
            keys.push(key(&f));
            push(&mut q, f);
        }
        keys.sort_unstable();
        let mut popped = Vec::new();
        for now in (0..=200).step_by(13) {
            let got = drain(&mut q, now);
            assert!(got.iter().all(|k| k.0 <= now), "early at {now}");
            assert!(
                q.next_ns().is_none_or(|n| n > now),
                "left a due one at {now}"
            );
            popped.extend(got);
        }
        popped.extend(drain(&mut q, u64::MAX));
        assert_eq!(q.len(), 0);
        assert_eq!(popped, keys);
    }

    /// `len` and `next_ns` agree with a plain model of each queue (the fifo front; the
    /// smallest delivery time) through random pushes and pops.
    #[test]
    fn len_and_next_ns_agree_with_a_model() {
        for order in [Order::Fifo, Order::Reorder] {
            let mut rng = Rng::new(4);
            let mut q = Queue::new(order);
            let mut model: Vec<Key> = Vec::new();
            let (mut now, mut last) = (0u64, 0u64);
            for tie in 0..20_000 {
                if rng.bernoulli(0.55) {
                    // Fifo deliveries are non-decreasing, as the pipeline makes them.
                    let d = match order {
                        Order::Fifo => last.max(now + rng.next_u64() % 50),
                        Order::Reorder => now + rng.next_u64() % 50,
                    };
                    last = d;
                    let f = flight(d, rng.next_u64() % 10, tie);
                    model.push(key(&f));
                    push(&mut q, f);
                } else {
                    now += rng.next_u64() % 10;
                    let want = match order {
                        Order::Fifo => model.first().copied(),
                        Order::Reorder => model.iter().min().copied(),
                    }
                    .filter(|k| k.0 <= now);
                    let got = q.pop_due(now).map(|f| key(&f));
                    assert_eq!(got, want, "{order:?} at {now}");
                    if let Some(k) = got {
                        let i = model.iter().position(|m| *m == k).unwrap();
                        model.remove(i);
                    }
                }
                assert_eq!(q.len(), model.len(), "{order:?}");
                let next = match order {
                    Order::Fifo => model.first().map(|k| k.0),
                    Order::Reorder => model.iter().map(|k| k.0).min(),
                };
                assert_eq!(q.next_ns(), next, "{order:?}");
            }
        }
    }
}
