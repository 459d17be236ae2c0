//! The sample layouts with a port (wave, power, model): their bytes as documented in
//! docs/wire-format.md, across the single-sample and batch messages.

use super::tests::sample;
use super::*;
use crate::msg::{Model, Port, Power, Wave};

#[test]
fn wave_and_power_samples_have_the_documented_layout() {
    let wave = Wave {
        w: [1.0, 2.0].into(),
        int: [3.0, 4.0].into(),
        energy: [5.0, 6.0].into(),
    };
    let s = StateSample {
        port: Port::Wave(wave),
        ..sample(7, 0.007, [0.1, 0.2, 0.3, 0.4])
    };
    let b = encode_state(&s).expect("two joints");
    assert_eq!(b.len(), WAVE_BYTES);
    assert_eq!(b.len(), 102);
    assert_eq!(&b[2..4], &8u16.to_le_bytes());
    assert_eq!(&b[20..22], &2u16.to_le_bytes());
    assert_eq!(&b[46..54], &0.4f64.to_le_bytes());
    for (i, v) in [1.0f64, 2.0, 3.0, 4.0, 5.0, 6.0].iter().enumerate() {
        assert_eq!(&b[54 + 8 * i..62 + 8 * i], &v.to_le_bytes());
    }
    assert_eq!(decode(&b), Ok(Message::State(s)));
    let power = Power {
        f: [-1.0, -2.0].into(),
        e_in: [0.5, 0.25].into(),
    };
    let p = StateSample {
        port: Port::Power(power),
        ..s
    };
    let b = encode_state(&p).expect("two joints");
    assert_eq!(b.len(), POWER_BYTES);
    assert_eq!(b.len(), 86);
    assert_eq!(&b[2..4], &9u16.to_le_bytes());
    for (i, v) in [-1.0f64, -2.0, 0.5, 0.25].iter().enumerate() {
        assert_eq!(&b[54 + 8 * i..62 + 8 * i], &v.to_le_bytes());
    }
    assert_eq!(decode(&b), Ok(Message::State(p)));
    // The kind fixes the length: a wave message of a power sample's size is refused.
    let mut bad = b.clone();
    bad[2..4].copy_from_slice(&8u16.to_le_bytes());
    assert!(matches!(
        decode(&bad),
        Err(CodecError::Size {
            kind: Kind::Wave,
            expected: 102,
            got: 86
        })
    ));
    // A non-finite port value is refused by name.
    let mut nan = wave;
    nan.energy[1] = f64::NAN;
    let e = decode(
        &encode_state(&StateSample {
            port: Port::Wave(nan),
            ..s
        })
        .expect("two joints"),
    );
    assert_eq!(e, Err(CodecError::NonFinite { field: "energy2" }));
    // Batches: the layout at offset 20, each sample 96 (wave) or 80 (power) bytes.
    let batch = States {
        first: 7,
        t_s: 0.007,
        layout: Layout::Wave,
        joints: 2,
        orders: 1,
        samples: vec![s, StateSample { seq: 8, ..s }],
    };
    let b = encode_states(&batch).expect("fits");
    assert_eq!(b.len(), 40 + 2 * 96);
    assert_eq!(&b[20..22], &1u16.to_le_bytes());
    assert_eq!(&b[40 + 96..48 + 96], &8u64.to_le_bytes());
    assert_eq!(decode(&b), Ok(Message::States(batch.clone())));
    // A sample of another layout than the batch's does not encode.
    let mixed = States {
        samples: vec![s, StateSample { seq: 8, ..p }],
        ..batch
    };
    assert_eq!(
        encode_states(&mixed),
        Err(CodecError::BadValue {
            field: "samples.layout",
            got: 2
        })
    );
    let steps = Steps {
        k: 7,
        t_s: 0.007,
        layout: Layout::Power,
        joints: 2,
        order: 0,
        received: 0,
        ticks: 1,
        bounds: vec![],
        deliveries: vec![(7, p)],
    };
    let b = encode_steps(&steps).expect("fits");
    assert_eq!(b.len(), 64 + 8 + 80);
    assert_eq!(&b[20..22], &2u16.to_le_bytes());
    assert_eq!(decode(&b), Ok(Message::Steps(steps.clone())));
    let wrong = Steps {
        deliveries: vec![(7, s)],
        ..steps
    };
    assert!(matches!(
        encode_steps(&wrong),
        Err(CodecError::BadValue {
            field: "deliveries.layout",
            ..
        })
    ));
}

#[test]
fn a_model_sample_has_six_values_whatever_the_joint_count() {
    let model = Model {
        normal: [0.0, -1.0, 0.0],
        d_m: -2.232,
        k_n_per_m: 9876.5,
        b_ns_per_m: 101.0,
    };
    let s = StateSample {
        port: Port::Model(model),
        ..sample(3, 0.003, [0.1, 0.2, 0.3, 0.4])
    };
    let b = encode_state(&s).expect("two joints");
    assert_eq!(b.len(), MODEL_BYTES);
    assert_eq!(b.len(), 102);
    assert_eq!(&b[0..2], &7u16.to_le_bytes());
    assert_eq!(&b[2..4], &10u16.to_le_bytes());
    for (i, v) in model.values().iter().enumerate() {
        assert_eq!(&b[54 + 8 * i..62 + 8 * i], &v.to_le_bytes());
    }
    assert_eq!(decode(&b), Ok(Message::State(s)));
    // Seven joints: the same six model values after q and q̇.
    let seven = StateSample {
        port: Port::Model(model),
        ..StateSample::state(3, 0.003, [0.5; 7], [0.25; 7])
    };
    let b7 = encode_state(&seven).expect("seven joints");
    assert_eq!(b7.len(), state_bytes(Layout::Model, 7));
    assert_eq!(b7.len(), 20 + 2 + 8 * 14 + 48);
    assert_eq!(decode(&b7), Ok(Message::State(seven)));
    // A NaN model value is refused by its name.
    let mut nan = model;
    nan.k_n_per_m = f64::NAN;
    let e = decode(
        &encode_state(&StateSample {
            port: Port::Model(nan),
            ..s
        })
        .expect("two joints"),
    );
    assert_eq!(e, Err(CodecError::NonFinite { field: "k_n_per_m" }));
    // A state message of a model sample's size is refused: the kind fixes the length.
    let mut bad = b.clone();
    bad[2..4].copy_from_slice(&1u16.to_le_bytes());
    assert!(matches!(
        decode(&bad),
        Err(CodecError::Size {
            kind: Kind::State,
            expected: 54,
            got: 102
        })
    ));
    // Inside a batch: 16 + 32 + 48 bytes a sample.
    let batch = States {
        first: 3,
        t_s: 0.003,
        layout: Layout::Model,
        joints: 2,
        orders: 1,
        samples: vec![s, StateSample { seq: 4, ..s }],
    };
    let bb = encode_states(&batch).expect("fits");
    assert_eq!(bb.len(), 40 + 2 * 96);
    assert_eq!(&bb[20..22], &3u16.to_le_bytes());
    assert_eq!(decode(&bb), Ok(Message::States(batch)));
}
