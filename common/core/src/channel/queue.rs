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
