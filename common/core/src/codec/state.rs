//! State samples: one side's sample as its own message, of kind [`Kind::State`],
//! [`Kind::Wave`], [`Kind::Power`] or [`Kind::Model`] after its port.

use super::error::{finite, CodecError};
use super::wire::{de, header, ser, with_joints, Arr, PortWire, WireModel, WirePower, WireWave};
use super::{Header, Kind, Message};
use crate::msg::{Port, StateSample};
use serde::{Deserialize, Serialize};

#[derive(Serialize, Deserialize)]
struct WireState<P, A> {
    header: Header,
    joints: u16,
    q: A,
    dq: A,
    port: P,
}

fn state_wire<P: PortWire<A>, A: Arr>(kind: Kind, s: &StateSample) -> Result<Vec<u8>, CodecError> {
    let port = P::from_port(&s.port).ok_or(CodecError::BadValue {
        field: "port",
        got: u64::from(s.port.layout().to_u16()),
    })?;
    ser(&WireState {
        header: header(kind, s.seq, s.t_s),
        joints: A::J as u16,
        q: A::of(&s.q),
        dq: A::of(&s.dq),
        port,
    })
}

/// Encodes a state sample of `j` joints: kind [`Kind::State`], [`Kind::Wave`],
/// [`Kind::Power`] or [`Kind::Model`] after its port ([`super::state_bytes`] bytes: 54,
/// 102, 86 and 102 for the paper's two-link arm). Fails when the sample has no joints, more than
/// [`crate::msg::MAX_JOINTS`], or arrays of different lengths.
pub fn encode_state(s: &StateSample) -> Result<Vec<u8>, CodecError> {
    if !s.is_consistent() {
        return Err(CodecError::BadValue {
            field: "joints",
            got: s.dq.len() as u64,
        });
    }
    with_joints!(s.joints(), |A| match s.port {
        Port::None => state_wire::<(), A>(Kind::State, s),
        Port::Wave(_) => state_wire::<WireWave<A>, A>(Kind::Wave, s),
        Port::Power(_) => state_wire::<WirePower<A>, A>(Kind::Power, s),
        Port::Model(_) => state_wire::<WireModel, A>(Kind::Model, s),
    })
}

/// Field names for the errors of the first joints (`q1` …); later joints share the name
/// of their array.
fn field(array: &'static str, j: usize) -> &'static str {
    const NAMES: [(&str, [&str; 8]); 7] = [
        ("q", ["q1", "q2", "q3", "q4", "q5", "q6", "q7", "q8"]),
        (
            "dq",
            ["dq1", "dq2", "dq3", "dq4", "dq5", "dq6", "dq7", "dq8"],
        ),
        ("w", ["w1", "w2", "w3", "w4", "w5", "w6", "w7", "w8"]),
        (
            "int",
            [
                "int1", "int2", "int3", "int4", "int5", "int6", "int7", "int8",
            ],
        ),
        (
            "energy",
            [
                "energy1", "energy2", "energy3", "energy4", "energy5", "energy6", "energy7",
                "energy8",
            ],
        ),
        ("f", ["f1", "f2", "f3", "f4", "f5", "f6", "f7", "f8"]),
        (
            "e_in",
            [
                "e_in1", "e_in2", "e_in3", "e_in4", "e_in5", "e_in6", "e_in7", "e_in8",
            ],
        ),
    ];
    NAMES
        .iter()
        .find(|(n, _)| *n == array)
        .and_then(|(_, f)| f.get(j).copied())
        .unwrap_or(array)
}

fn check_sample(s: &StateSample) -> Result<(), CodecError> {
    finite("t_s", s.t_s)?;
    let arrays = [("q", &s.q), ("dq", &s.dq)]
        .into_iter()
        .chain(s.port.arrays());
    for (name, values) in arrays {
        for (j, v) in values.iter().enumerate() {
            finite(field(name, j), *v)?;
        }
    }
    if let Port::Model(m) = &s.port {
        const NAMES: [&str; 6] = [
            "normal_x",
            "normal_y",
            "normal_z",
            "d_m",
            "k_n_per_m",
            "b_ns_per_m",
        ];
        for (name, v) in NAMES.into_iter().zip(m.values()) {
            finite(name, v)?;
        }
    }
    Ok(())
}

pub(super) fn decode_state<P: PortWire<A>, A: Arr>(bytes: &[u8]) -> Result<Message, CodecError> {
    let w: WireState<P, A> = de(bytes)?;
    let s = StateSample {
        seq: w.header.seq,
        t_s: w.header.t_s,
        q: w.q.joints(),
        dq: w.dq.joints(),
        port: w.port.into_port(),
    };
    check_sample(&s)?;
    Ok(Message::State(s))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::codec::tests::sample;
    use crate::codec::{STATE_BYTES, VERSION};

    #[test]
    fn state_layout_is_the_documented_one() {
        let s = sample(0x0102_0304_0506_0708, 1.5, [1.0, -2.0, 0.25, 3.0]);
        let b = encode_state(&s).expect("two joints");
        assert_eq!(b.len(), STATE_BYTES);
        assert_eq!(b.len(), 54);
        assert_eq!(&b[0..2], &VERSION.to_le_bytes());
        assert_eq!(&b[2..4], &1u16.to_le_bytes());
        assert_eq!(&b[4..12], &s.seq.to_le_bytes());
        assert_eq!(&b[12..20], &1.5f64.to_le_bytes());
        assert_eq!(&b[20..22], &2u16.to_le_bytes());
        assert_eq!(&b[22..30], &1.0f64.to_le_bytes());
        assert_eq!(&b[30..38], &(-2.0f64).to_le_bytes());
        assert_eq!(&b[38..46], &0.25f64.to_le_bytes());
        assert_eq!(&b[46..54], &3.0f64.to_le_bytes());
    }

    #[test]
    fn a_seven_joint_sample_has_the_documented_layout_and_its_count_is_checked() {
        let q: Vec<f64> = (0..7).map(|i| i as f64).collect();
        let dq: Vec<f64> = (0..7).map(|i| -(i as f64)).collect();
        let s = StateSample {
            seq: 3,
            t_s: 0.003,
            q: crate::msg::Joints::from_slice(&q).expect("7 joints"),
            dq: crate::msg::Joints::from_slice(&dq).expect("7 joints"),
            port: Port::None,
        };
        let b = encode_state(&s).expect("7 joints");
        assert_eq!(
            b.len(),
            crate::codec::state_bytes(crate::msg::Layout::State, 7)
        );
        assert_eq!(b.len(), 22 + 7 * 16);
        assert_eq!(&b[20..22], &7u16.to_le_bytes());
        assert_eq!(&b[22 + 7 * 8..30 + 7 * 8], &(-0.0f64).to_le_bytes());
        assert_eq!(crate::codec::decode(&b), Ok(Message::State(s)));
        // A count that disagrees with the length is refused before anything is parsed.
        let mut other = b.clone();
        other[20..22].copy_from_slice(&6u16.to_le_bytes());
        assert!(matches!(
            crate::codec::decode(&other),
            Err(CodecError::Size { .. })
        ));
        for bad in [0u16, 9, u16::MAX] {
            other[20..22].copy_from_slice(&bad.to_le_bytes());
            assert_eq!(
                crate::codec::decode(&other),
                Err(CodecError::BadValue {
                    field: "joints",
                    got: u64::from(bad)
                })
            );
        }
    }
}
