//! Tests of the whole codec: layouts across message families, the header checks, and
//! round trips, truncations and random bytes over every message.

use super::*;
use crate::msg::{Model, Port, Power, Wave};
use proptest::prelude::*;

pub(super) fn sample(seq: u64, t_s: f64, v: [f64; 4]) -> StateSample {
    StateSample::state(seq, t_s, [v[0], v[1]], [v[2], v[3]])
}

/// A port of `layout` whose values are `v` (cycled).
fn port_of(layout: Layout, v: &[f64]) -> Port {
    let g = |i: usize| v[i % v.len()];
    match layout {
        Layout::State => Port::None,
        Layout::Wave => Port::Wave(Wave {
            w: [g(0), g(1)].into(),
            int: [g(2), g(3)].into(),
            energy: [g(4), g(5)].into(),
        }),
        Layout::Power => Port::Power(Power {
            f: [g(0), g(1)].into(),
            e_in: [g(2), g(3)].into(),
        }),
        Layout::Model => Port::Model(Model {
            normal: [g(0), g(1), g(2)],
            d_m: g(3),
            k_n_per_m: g(4),
            b_ns_per_m: g(5),
        }),
    }
}

fn arb_layout() -> impl Strategy<Value = Layout> {
    prop_oneof![
        Just(Layout::State),
        Just(Layout::Wave),
        Just(Layout::Power),
        Just(Layout::Model)
    ]
}

fn finite_f64() -> impl Strategy<Value = f64> {
    prop_oneof![
        any::<f64>().prop_filter("finite", |v| v.is_finite()),
        Just(0.0),
        Just(-0.0),
        Just(f64::MIN_POSITIVE),
        Just(f64::MAX),
    ]
}

fn arb_sample(layout: Layout) -> impl Strategy<Value = StateSample> {
    (
        any::<u64>(),
        finite_f64(),
        [finite_f64(), finite_f64(), finite_f64(), finite_f64()],
        [
            finite_f64(),
            finite_f64(),
            finite_f64(),
            finite_f64(),
            finite_f64(),
            finite_f64(),
        ],
    )
        .prop_map(move |(seq, t, v, p)| StateSample {
            port: port_of(layout, &p),
            ..sample(seq, t, v)
        })
}

fn arb_message() -> impl Strategy<Value = Message> {
    prop_oneof![
        arb_layout()
            .prop_flat_map(arb_sample)
            .prop_map(Message::State),
        (
            any::<u64>(),
            finite_f64(),
            0usize..4,
            proptest::collection::vec(any::<f64>(), 0..100)
        )
            .prop_map(|(first, t_s, rows, pool)| {
                // Any f64 (NaN and infinities included), `rows` whole rows.
                let values = (0..rows * crate::log::COLUMNS.len())
                    .map(|i| pool.get(i).copied().unwrap_or(i as f64))
                    .collect();
                Message::Rows(Rows {
                    first,
                    t_s,
                    columns: crate::log::COLUMNS.len(),
                    values,
                })
            }),
        arb_layout()
            .prop_flat_map(|layout| (
                Just(layout),
                0u64..1 << 40,
                finite_f64(),
                any::<(u64, u64)>(),
                0u64..50,
                proptest::collection::vec((0u64..50, 0.0f64..1e3), 0..10),
                proptest::collection::vec((0u64..50, arb_sample(layout)), 0..20)
            ))
            .prop_map(
                |(layout, k, t_s, (order, received), ticks, mut bounds, mut deliveries)| {
                    // Entries within the message's ticks, in tick order.
                    let span = ticks.max(1);
                    for b in &mut bounds {
                        b.0 = k + b.0 % span;
                    }
                    for d in &mut deliveries {
                        d.0 = k + d.0 % span;
                    }
                    bounds.sort_by_key(|b| b.0);
                    deliveries.sort_by_key(|d| d.0);
                    Message::Steps(Steps {
                        k,
                        t_s,
                        layout,
                        joints: 2,
                        order,
                        received,
                        ticks,
                        bounds,
                        deliveries,
                    })
                }
            ),
        arb_layout()
            .prop_flat_map(|layout| (
                Just(layout),
                0u64..1 << 40,
                any::<u64>(),
                proptest::collection::vec(arb_sample(layout), 0..20)
            ))
            .prop_map(|(layout, first, orders, mut samples)| {
                for (i, s) in samples.iter_mut().enumerate() {
                    s.seq = first + i as u64;
                }
                let t_s = samples.first().map_or(0.0, |s| s.t_s);
                Message::States(States {
                    first,
                    t_s,
                    layout,
                    joints: 2,
                    orders,
                    samples,
                })
            }),
        (
            any::<u64>(),
            finite_f64(),
            any::<u64>(),
            any::<u64>(),
            any::<u64>(),
            any::<u64>(),
            any::<bool>()
        )
            .prop_map(|(seq, t_s, epoch_unix_ns, fingerprint, steps, dt_ns, rt)| {
                Message::RunInfo(RunInfo {
                    seq,
                    t_s,
                    epoch_unix_ns,
                    fingerprint,
                    steps,
                    dt_ns,
                    clock: if rt {
                        ClockKind::Realtime
                    } else {
                        ClockKind::Sim
                    },
                })
            }),
        (
            any::<u64>(),
            finite_f64(),
            1u16..=2,
            any::<u64>(),
            any::<u64>()
        )
            .prop_map(|(seq, t_s, r, epoch_unix_ns, fingerprint)| {
                Message::Stop(Stop {
                    seq,
                    t_s,
                    reason: StopReason::from_u16(r),
                    epoch_unix_ns,
                    fingerprint,
                })
            }),
        (any::<u64>(), finite_f64(), 0.0f64..1e6)
            .prop_map(|(k, t_s, bound_s)| Message::Bound(Bound { k, t_s, bound_s })),
    ]
}

#[test]
fn steps_states_run_info_and_stop_layouts() {
    let d = sample(7, 0.007, [1.0, 2.0, 3.0, 4.0]);
    let b = encode_steps(&Steps {
        k: 9,
        t_s: 0.009,
        layout: Layout::State,
        joints: 2,
        order: 3,
        received: 8,
        ticks: 2,
        bounds: vec![(10, 0.5)],
        deliveries: vec![(9, d), (10, d)],
    })
    .expect("fits");
    assert_eq!(b.len(), 64 + 16 + 2 * 56);
    assert_eq!(&b[2..4], &2u16.to_le_bytes());
    assert_eq!(&b[4..12], &9u64.to_le_bytes());
    assert_eq!(&b[20..22], &0u16.to_le_bytes());
    assert_eq!(&b[22..24], &2u16.to_le_bytes());
    assert_eq!(&b[24..32], &3u64.to_le_bytes());
    assert_eq!(&b[32..40], &8u64.to_le_bytes());
    assert_eq!(&b[40..48], &2u64.to_le_bytes());
    assert_eq!(&b[48..56], &1u64.to_le_bytes());
    assert_eq!(&b[56..64], &10u64.to_le_bytes());
    assert_eq!(&b[64..72], &0.5f64.to_le_bytes());
    assert_eq!(&b[72..80], &2u64.to_le_bytes());
    assert_eq!(&b[80..88], &9u64.to_le_bytes());
    assert_eq!(&b[88..96], &7u64.to_le_bytes());
    assert_eq!(&b[96..104], &0.007f64.to_le_bytes());
    assert_eq!(&b[136..144], &10u64.to_le_bytes());
    // An entry outside the message's ticks, or going back, is rejected.
    let mut bad = b.clone();
    bad[136..144].copy_from_slice(&11u64.to_le_bytes());
    assert!(matches!(
        decode(&bad),
        Err(CodecError::BadValue {
            field: "deliveries.tick",
            ..
        })
    ));
    bad[136..144].copy_from_slice(&8u64.to_le_bytes());
    assert!(matches!(decode(&bad), Err(CodecError::BadValue { .. })));
    // Another joint count changes every delivery's size: the length no longer agrees.
    let mut bad = b.clone();
    bad[22..24].copy_from_slice(&3u16.to_le_bytes());
    assert!(matches!(decode(&bad), Err(CodecError::Size { .. })));
    bad[22..24].copy_from_slice(&0u16.to_le_bytes());
    assert_eq!(
        decode(&bad),
        Err(CodecError::BadValue {
            field: "joints",
            got: 0
        })
    );
    // A count that disagrees with the length is a length error, before any allocation.
    let mut bad = b.clone();
    bad[48..56].copy_from_slice(&u64::MAX.to_le_bytes());
    assert!(matches!(decode(&bad), Err(CodecError::Size { .. })));
    // Another layout changes every delivery's size: the length no longer agrees.
    let mut bad = b.clone();
    bad[20..22].copy_from_slice(&1u16.to_le_bytes());
    assert!(matches!(decode(&bad), Err(CodecError::Size { .. })));
    bad[20..22].copy_from_slice(&3u16.to_le_bytes());
    assert!(matches!(decode(&bad), Err(CodecError::Size { .. })));
    bad[20..22].copy_from_slice(&4u16.to_le_bytes());
    assert_eq!(
        decode(&bad),
        Err(CodecError::BadValue {
            field: "layout",
            got: 4
        })
    );
    let b = encode_states(&States {
        first: 5,
        t_s: 0.005,
        layout: Layout::State,
        joints: 2,
        orders: 4,
        samples: vec![sample(5, 0.005, [1.0; 4]), sample(6, 0.006, [2.0; 4])],
    })
    .expect("fits");
    assert_eq!(b.len(), 40 + 2 * 48);
    assert_eq!(&b[2..4], &6u16.to_le_bytes());
    assert_eq!(&b[4..12], &5u64.to_le_bytes());
    assert_eq!(&b[20..22], &0u16.to_le_bytes());
    assert_eq!(&b[22..24], &2u16.to_le_bytes());
    assert_eq!(&b[24..32], &4u64.to_le_bytes());
    assert_eq!(&b[32..40], &2u64.to_le_bytes());
    assert_eq!(&b[40..48], &5u64.to_le_bytes());
    assert_eq!(&b[88..96], &6u64.to_le_bytes());
    // Samples must be consecutive.
    let mut bad = b.clone();
    bad[88..96].copy_from_slice(&7u64.to_le_bytes());
    assert!(matches!(
        decode(&bad),
        Err(CodecError::BadValue {
            field: "samples.seq",
            ..
        })
    ));
    let r = RunInfo {
        seq: 0,
        t_s: 0.0,
        epoch_unix_ns: 11,
        fingerprint: 12,
        steps: 13,
        dt_ns: 14,
        clock: ClockKind::Realtime,
    };
    let b = encode_run_info(&r);
    assert_eq!(b.len(), RUN_INFO_BYTES);
    assert_eq!(&b[20..28], &11u64.to_le_bytes());
    assert_eq!(&b[28..36], &12u64.to_le_bytes());
    assert_eq!(&b[36..44], &13u64.to_le_bytes());
    assert_eq!(&b[44..52], &14u64.to_le_bytes());
    assert_eq!(&b[52..54], &1u16.to_le_bytes());
    let b = encode_stop(&Stop {
        seq: 1,
        t_s: 0.0,
        reason: StopReason::Failed,
        epoch_unix_ns: 21,
        fingerprint: 22,
    });
    assert_eq!(b.len(), STOP_BYTES);
    assert_eq!(b.len(), 38);
    assert_eq!(&b[20..22], &2u16.to_le_bytes());
    assert_eq!(&b[22..30], &21u64.to_le_bytes());
    assert_eq!(&b[30..38], &22u64.to_le_bytes());
}

#[test]
fn wrong_version_kind_and_size_are_rejected() {
    let mut b = encode_state(&sample(1, 0.0, [0.0; 4])).expect("two joints");
    b[0] = 1;
    assert_eq!(
        decode(&b),
        Err(CodecError::Version {
            expected: VERSION,
            got: 1
        })
    );
    let mut b = encode_state(&sample(1, 0.0, [0.0; 4])).expect("two joints");
    b[2] = 99;
    assert_eq!(decode(&b), Err(CodecError::UnknownKind { got: 99 }));
    let mut b = encode_state(&sample(1, 0.0, [0.0; 4])).expect("two joints");
    b.push(0);
    assert!(matches!(
        decode(&b),
        Err(CodecError::Size {
            kind: Kind::State,
            ..
        })
    ));
    assert!(matches!(
        decode(&b[..10]),
        Err(CodecError::TooShort { got: 10, .. })
    ));
    assert!(matches!(
        decode(&[]),
        Err(CodecError::TooShort { got: 0, .. })
    ));
    // A batch whose count disagrees with its length.
    let d = sample(7, 0.0, [0.0; 4]);
    let mut b = encode_states(&States {
        first: 7,
        t_s: 0.0,
        layout: Layout::State,
        joints: 2,
        orders: 0,
        samples: vec![d],
    })
    .expect("fits");
    b[32..40].copy_from_slice(&u64::MAX.to_le_bytes());
    assert!(matches!(
        decode(&b),
        Err(CodecError::Size {
            kind: Kind::States,
            ..
        })
    ));
    // Unknown clock.
    let mut b = encode_run_info(&RunInfo {
        seq: 0,
        t_s: 0.0,
        epoch_unix_ns: 0,
        fingerprint: 0,
        steps: 0,
        dt_ns: 0,
        clock: ClockKind::Sim,
    });
    b[52] = 7;
    assert_eq!(
        decode(&b),
        Err(CodecError::BadValue {
            field: "clock",
            got: 7
        })
    );
    let big = vec![0u8; MAX_MESSAGE_BYTES + 1];
    assert!(matches!(decode(&big), Err(CodecError::TooLarge { .. })));
}

#[test]
fn non_finite_values_are_rejected_by_field() {
    for (i, field) in ["t_s", "q1", "q2", "dq1", "dq2"].iter().enumerate() {
        for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            let mut v = [0.0, 1.0, 2.0, 3.0, 4.0];
            v[i] = bad;
            let s = sample(3, v[0], [v[1], v[2], v[3], v[4]]);
            let e = decode(&encode_state(&s).expect("two joints")).expect_err("non-finite");
            assert_eq!(e, CodecError::NonFinite { field });
            assert!(e.is_non_finite());
            let step = Steps {
                k: 1,
                t_s: 0.0,
                layout: Layout::State,
                joints: 2,
                order: 0,
                received: 0,
                ticks: 1,
                bounds: vec![],
                deliveries: vec![(1, s)],
            };
            let batch = States {
                first: 3,
                t_s: 0.0,
                layout: Layout::State,
                joints: 2,
                orders: 0,
                samples: vec![s],
            };
            // In lockstep batches a diverged plant's q and q̇ pass (the receiving
            // side judges them, as in `teleop sim`); a time never does.
            let steps = decode(&encode_steps(&step).expect("fits"));
            let states = decode(&encode_states(&batch).expect("fits"));
            if i == 0 {
                assert!(steps.expect_err("t_s in a step").is_non_finite());
                assert!(states.expect_err("t_s in a batch").is_non_finite());
            } else {
                assert!(matches!(steps, Ok(Message::Steps(_))), "{steps:?}");
                assert!(matches!(states, Ok(Message::States(_))), "{states:?}");
            }
        }
    }
}

#[test]
fn fingerprint_tells_scenarios_apart() {
    assert_eq!(fingerprint("a = 1"), fingerprint("a = 1"));
    assert_ne!(fingerprint("a = 1"), fingerprint("a = 2"));
}

proptest! {
    #[test]
    fn every_message_round_trips(m in arb_message()) {
        let b = encode(&m).expect("encodes");
        prop_assert!(b.len() <= SEND_MESSAGE_BYTES);
        let back = decode(&b).expect("decodes");
        // Bitwise comparison of floats, so -0.0 and 0.0 are told apart.
        prop_assert_eq!(format!("{back:?}"), format!("{m:?}"));
        prop_assert_eq!(encode(&back).expect("re-encodes"), b);
    }

    #[test]
    fn every_truncation_and_extension_is_an_error(m in arb_message(), extra in 1usize..64) {
        let b = encode(&m).expect("encodes");
        for n in 0..b.len() {
            prop_assert!(decode(&b[..n]).is_err(), "truncated to {n}");
        }
        let mut longer = b.clone();
        longer.extend(std::iter::repeat_n(0u8, extra));
        // A step can only grow by whole deliveries and then its count disagrees.
        prop_assert!(decode(&longer).is_err());
    }

    #[test]
    fn random_bytes_never_panic(bytes in proptest::collection::vec(any::<u8>(), 0..300)) {
        let _ = decode(&bytes);
    }

    #[test]
    fn random_bytes_behind_a_valid_header_never_panic(
        kind in 0u16..8,
        body in proptest::collection::vec(any::<u8>(), 0..200),
    ) {
        let mut b = Vec::new();
        b.extend_from_slice(&VERSION.to_le_bytes());
        b.extend_from_slice(&kind.to_le_bytes());
        b.extend_from_slice(&[0u8; 16]);
        b.extend_from_slice(&body);
        if let Ok(m) = decode(&b) {
            // Whatever decodes re-encodes to the same bytes.
            prop_assert_eq!(encode(&m).expect("re-encodes"), b);
        }
    }
}
