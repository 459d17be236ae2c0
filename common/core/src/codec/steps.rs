//! The lockstep batches: [`Steps`] (emulator → side: step orders for consecutive ticks)
//! and [`States`] (side → emulator: consecutive samples).

use super::error::CodecError;
use super::wire::{de, header, ser, wire_sample, with_joints, Arr, PortWire, WireSample};
use super::wire::{WireModel, WirePower, WireWave};
use super::{
    delivery_bytes, max_samples, sample_bytes, Header, Kind, SEND_MESSAGE_BYTES, STATES_BASE_BYTES,
    STEPS_BASE_BYTES, TICK_BOUND_BYTES,
};
use crate::msg::{Layout, StateSample};
use serde::{Deserialize, Serialize};

/// Lockstep, emulator → side: step orders for the ticks `k .. k + ticks`. For each tick
/// in turn the side applies that tick's bounds, then its deliveries (in order), then runs
/// the step. `ticks` may be 0: the message only carries entries for tick `k`, and more
/// for it follow (a tick with more deliveries than one message holds).
#[derive(Debug, Clone, PartialEq)]
pub struct Steps {
    /// First tick (header `seq`).
    pub k: u64,
    /// Its time k·dt, s (header `t_s`).
    pub t_s: f64,
    /// The layout of every delivery (the run's controller: [`Layout`]).
    pub layout: Layout,
    /// The joint count of every delivery (the run's arm).
    pub joints: usize,
    /// This message's place among the emulator's messages to this side (0, 1, …): a copy
    /// is told apart, a gap means one was lost.
    pub order: u64,
    /// Samples of this side the emulator has taken (seq `0..received`): the side sends
    /// again only the ones after.
    pub received: u64,
    /// Ticks to run, from `k` on.
    pub ticks: u64,
    /// (tick, bound s) pairs, ticks non-decreasing, within the message's ticks.
    pub bounds: Vec<(u64, f64)>,
    /// (tick, sample) pairs in delivery order, ticks non-decreasing, within its ticks.
    pub deliveries: Vec<(u64, StateSample)>,
}

impl Steps {
    /// Encoded size of a message with `bounds` bounds and `deliveries` deliveries of
    /// `layout` and `joints` joints.
    pub fn bytes(layout: Layout, joints: usize, bounds: usize, deliveries: usize) -> usize {
        STEPS_BASE_BYTES + bounds * TICK_BOUND_BYTES + deliveries * delivery_bytes(layout, joints)
    }

    /// The ticks its entries may name: `k .. k + max(ticks, 1)`.
    fn tick_range(&self) -> std::ops::Range<u64> {
        self.k..self.k.saturating_add(self.ticks.max(1))
    }
}

/// Lockstep, side → emulator: consecutive samples, seq `first ..`, and how many of the
/// emulator's [`Steps`] messages the side has taken.
#[derive(Debug, Clone, PartialEq)]
pub struct States {
    /// Sequence number of the first sample (header `seq`; with no samples, the next one).
    pub first: u64,
    /// Its time, s (header `t_s`; 0 with no samples).
    pub t_s: f64,
    /// The layout of every sample (the run's controller: [`Layout`]).
    pub layout: Layout,
    /// The joint count of every sample (the run's arm).
    pub joints: usize,
    /// [`Steps`] messages taken (orders `0..orders`): the emulator sends again only the
    /// ones after.
    pub orders: u64,
    /// The samples, seq `first, first + 1, …`.
    pub samples: Vec<StateSample>,
}

#[derive(Serialize, Deserialize)]
struct WireSteps<P, A> {
    header: Header,
    layout: u16,
    joints: u16,
    order: u64,
    received: u64,
    ticks: u64,
    bounds: Vec<(u64, f64)>,
    deliveries: Vec<(u64, WireSample<P, A>)>,
}

#[derive(Serialize, Deserialize)]
struct WireStates<P, A> {
    header: Header,
    layout: u16,
    joints: u16,
    orders: u64,
    samples: Vec<WireSample<P, A>>,
}

fn steps_wire<P: PortWire<A>, A: Arr>(m: &Steps) -> Result<Vec<u8>, CodecError> {
    let deliveries = m
        .deliveries
        .iter()
        .map(|(k, d)| Ok((*k, wire_sample::<P, A>(d, "deliveries.layout")?)))
        .collect::<Result<Vec<_>, CodecError>>()?;
    ser(&WireSteps {
        header: header(Kind::Steps, m.k, m.t_s),
        layout: <P as PortWire<A>>::LAYOUT.to_u16(),
        joints: A::J as u16,
        order: m.order,
        received: m.received,
        ticks: m.ticks,
        bounds: m.bounds.clone(),
        deliveries,
    })
}

/// Encodes a batch of step orders ([`Steps::bytes`] bytes). Fails when that is more than
/// [`SEND_MESSAGE_BYTES`], or when a delivery is not of the message's layout.
pub fn encode_steps(m: &Steps) -> Result<Vec<u8>, CodecError> {
    let got = Steps::bytes(m.layout, m.joints, m.bounds.len(), m.deliveries.len());
    if got > SEND_MESSAGE_BYTES {
        return Err(CodecError::TooLarge {
            got,
            limit: SEND_MESSAGE_BYTES,
        });
    }
    with_joints!(m.joints, |A| match m.layout {
        Layout::State => steps_wire::<(), A>(m),
        Layout::Wave => steps_wire::<WireWave<A>, A>(m),
        Layout::Power => steps_wire::<WirePower<A>, A>(m),
        Layout::Model => steps_wire::<WireModel, A>(m),
    })
}

fn states_wire<P: PortWire<A>, A: Arr>(m: &States) -> Result<Vec<u8>, CodecError> {
    let samples = m
        .samples
        .iter()
        .map(|d| wire_sample::<P, A>(d, "samples.layout"))
        .collect::<Result<Vec<_>, CodecError>>()?;
    ser(&WireStates {
        header: header(Kind::States, m.first, m.t_s),
        layout: <P as PortWire<A>>::LAYOUT.to_u16(),
        joints: A::J as u16,
        orders: m.orders,
        samples,
    })
}

/// Encodes a batch of samples (40 + n·[`sample_bytes`] bytes). Fails with more than
/// [`max_samples`] samples, or one not of the message's layout and joint count.
pub fn encode_states(m: &States) -> Result<Vec<u8>, CodecError> {
    if m.samples.len() > max_samples(m.layout, m.joints.max(1)) {
        return Err(CodecError::TooLarge {
            got: STATES_BASE_BYTES + m.samples.len() * sample_bytes(m.layout, m.joints),
            limit: SEND_MESSAGE_BYTES,
        });
    }
    with_joints!(m.joints, |A| match m.layout {
        Layout::State => states_wire::<(), A>(m),
        Layout::Wave => states_wire::<WireWave<A>, A>(m),
        Layout::Power => states_wire::<WirePower<A>, A>(m),
        Layout::Model => states_wire::<WireModel, A>(m),
    })
}

/// The first of `ticks` outside the message's ticks or below the one before it.
pub(super) fn out_of_order(m: &Steps, ticks: impl Iterator<Item = u64>) -> Option<u64> {
    let range = m.tick_range();
    let mut prev = m.k;
    for t in ticks {
        if t < prev || !range.contains(&t) {
            return Some(t);
        }
        prev = t;
    }
    None
}

pub(super) fn decode_steps<P: PortWire<A>, A: Arr>(bytes: &[u8]) -> Result<Steps, CodecError> {
    let w: WireSteps<P, A> = de(bytes)?;
    Ok(Steps {
        k: w.header.seq,
        t_s: w.header.t_s,
        layout: <P as PortWire<A>>::LAYOUT,
        joints: A::J,
        order: w.order,
        received: w.received,
        ticks: w.ticks,
        bounds: w.bounds,
        deliveries: w
            .deliveries
            .into_iter()
            .map(|(k, d)| (k, StateSample::from(d)))
            .collect(),
    })
}

pub(super) fn decode_states<P: PortWire<A>, A: Arr>(bytes: &[u8]) -> Result<States, CodecError> {
    let w: WireStates<P, A> = de(bytes)?;
    Ok(States {
        first: w.header.seq,
        t_s: w.header.t_s,
        layout: <P as PortWire<A>>::LAYOUT,
        joints: A::J,
        orders: w.orders,
        samples: w.samples.into_iter().map(StateSample::from).collect(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::codec::tests::sample;
    use crate::codec::{decode, Message};

    #[test]
    fn too_many_samples_do_not_encode() {
        for layout in [Layout::State, Layout::Wave, Layout::Power, Layout::Model] {
            let d = StateSample {
                port: layout.zero(2),
                ..sample(0, 0.0, [0.0; 4])
            };
            let many = |n: usize| States {
                first: 0,
                t_s: 0.0,
                layout,
                joints: 2,
                orders: 0,
                samples: (0..n as u64).map(|i| StateSample { seq: i, ..d }).collect(),
            };
            let most = max_samples(layout, 2);
            assert!(matches!(
                encode_states(&many(most + 1)),
                Err(CodecError::TooLarge { .. })
            ));
            let b = encode_states(&many(most)).expect("the largest batch fits");
            assert!(b.len() <= SEND_MESSAGE_BYTES);
            assert_eq!(decode(&b), Ok(Message::States(many(most))));
            // A foreign sender's bigger batch, up to what a decoder accepts, still decodes.
            let accepted =
                (crate::codec::MAX_MESSAGE_BYTES - STATES_BASE_BYTES) / sample_bytes(layout, 2);
            assert!(accepted > most);
            let big = match layout {
                Layout::State => states_wire::<(), [f64; 2]>(&many(accepted)),
                Layout::Wave => states_wire::<WireWave<[f64; 2]>, [f64; 2]>(&many(accepted)),
                Layout::Power => states_wire::<WirePower<[f64; 2]>, [f64; 2]>(&many(accepted)),
                Layout::Model => states_wire::<WireModel, [f64; 2]>(&many(accepted)),
            }
            .expect("encodes");
            assert!(big.len() > SEND_MESSAGE_BYTES && big.len() <= crate::codec::MAX_MESSAGE_BYTES);
            assert_eq!(decode(&big), Ok(Message::States(many(accepted))));
            let steps = |n: usize| Steps {
                k: 0,
                t_s: 0.0,
                layout,
                joints: 2,
                order: 0,
                received: 0,
                ticks: 1,
                bounds: vec![],
                deliveries: vec![(0, d); n],
            };
            let fits = (SEND_MESSAGE_BYTES - STEPS_BASE_BYTES) / delivery_bytes(layout, 2);
            assert!(encode_steps(&steps(fits)).is_ok());
            assert!(matches!(
                encode_steps(&steps(fits + 1)),
                Err(CodecError::TooLarge { .. })
            ));
        }
    }
}
