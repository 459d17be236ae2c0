//! Realtime bursts: samples run back to back (a side's catch-up after a host stall, the
//! emulator's releases after its own) sent as few messages as possible: runs of consecutive
//! sequence numbers, each one realtime `States` batch (`orders` = 0), a lone sample a
//! `State`. The receivers (the emulator's inlets, a side's inlet, the README's observer)
//! take a batch's samples one by one, in order.

use teleop_common::codec;
use teleop_common::msg::StateSample;

/// `burst` cut into messages: runs of consecutive sequence numbers (a full queue drops the
/// oldest, so a burst is consecutive but for that), each at most one `States` long.
pub fn runs(burst: &[StateSample]) -> Vec<&[StateSample]> {
    let mut out = Vec::new();
    let mut start = 0;
    for i in 1..=burst.len() {
        let cut = i == burst.len()
            || burst[i].seq != burst[i - 1].seq.wrapping_add(1)
            || i - start
                >= codec::max_samples(burst[start].port.layout(), burst[start].joints().max(1));
        if cut {
            out.push(&burst[start..i]);
            start = i;
        }
    }
    out
}

/// One sample as a `State`, consecutive ones as a realtime `States` (`orders` = 0).
pub fn encode(part: &[StateSample]) -> Result<Vec<u8>, codec::CodecError> {
    match part {
        [one] => codec::encode_state(one),
        _ => codec::encode_states(&codec::States {
            first: part[0].seq,
            t_s: part[0].t_s,
            layout: part[0].port.layout(),
            joints: part[0].joints(),
            orders: 0,
            samples: part.to_vec(),
        }),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use teleop_common::msg::{Joints, Port};

    fn sample(seq: u64) -> StateSample {
        StateSample {
            seq,
            t_s: seq as f64 * 1e-3,
            q: Joints::from_slice(&[0.1, 0.2]).expect("2 joints"),
            dq: Joints::from_slice(&[0.0, 0.0]).expect("2 joints"),
            port: Port::None,
        }
    }

    #[test]
    fn a_burst_goes_as_consecutive_batches_and_decodes_to_the_same_samples() {
        let most = codec::max_samples(teleop_common::msg::Layout::State, 2);
        // 3000 back to back, a gap (a full queue dropped the oldest), then 5 more.
        let burst: Vec<StateSample> = (0..3000).chain(3100..3105).map(sample).collect();
        let parts = runs(&burst);
        let lens: Vec<usize> = parts.iter().map(|p| p.len()).collect();
        assert_eq!(lens.iter().sum::<usize>(), burst.len());
        assert!(lens.iter().all(|&l| l <= most), "{lens:?}");
        assert_eq!(lens.len(), 3000usize.div_ceil(most) + 1, "{lens:?}");
        let mut back = Vec::new();
        for p in &parts {
            match codec::decode(&encode(p).expect("encodes")).expect("decodes") {
                codec::Message::States(b) => {
                    assert_eq!(b.orders, 0);
                    back.extend(b.samples);
                }
                other => panic!("expected States, got {other:?}"),
            }
        }
        assert_eq!(back, burst);
        // One sample alone is a plain State, as in steady running.
        let one = [sample(7)];
        assert!(matches!(
            codec::decode(&encode(&one).expect("encodes")).expect("decodes"),
            codec::Message::State(s) if s == one[0]
        ));
        assert!(runs(&[]).is_empty());
    }
}
