//! The CDR codec: round trips, golden byte vectors, and rejection of bad input.
//!
//! The golden vectors were computed by hand from the CDR rules (4-byte CDR_LE encapsulation
//! header, then each field little endian, aligned to its size relative to the byte after the
//! header). A test failing against them means a protocol migration is genuinely required, not
//! that the vector needs updating.

use flatflow_msgs::*;

fn header(seq: u64, stamp_ns: u64) -> SeqStamp {
    SeqStamp { seq, stamp_ns }
}

fn round_trip<M: Message>(msg: M) {
    let bytes = encode(&msg);
    assert_eq!(bytes[..4], CDR_LE_HEADER, "{}", M::TYPE_NAME);
    assert_eq!(decode::<M>(&bytes), Ok(msg), "{}", M::TYPE_NAME);
}

fn sample_window() -> ReferenceWindow {
    let mut w = ReferenceWindow {
        header: header(5, 500_000_000),
        tick: 5,
        dt_s: 0.1,
        len: 3,
        shaped: 1,
        fallback: 0,
        ..Default::default()
    };
    for (i, p) in w.points.iter_mut().take(3).enumerate() {
        let s = i as f64;
        *p = RefPoint {
            pos_m: [s, -s, 1.0 + s],
            vel_mps: [0.1, 0.2, 0.3],
            acc_mps2: [-0.1, 0.0, 0.0],
            jerk_mps3: [0.0, 0.5, 0.0],
            yaw_rad: 0.25 * s,
            yaw_rate_radps: -0.01,
        };
    }
    w
}

#[test]
fn plant_messages_round_trip() {
    round_trip(Measurement {
        header: header(1, 10_000_000),
        pos_m: [1.0, -2.0, 3.5],
        vel_mps: [0.1, 0.2, -0.3],
        att_rad: [0.01, -0.02, 1.57],
    });
    round_trip(TrueState {
        header: header(2, 20_000_000),
        pos_m: [1.0, 2.0, 3.0],
        vel_mps: [4.0, 5.0, 6.0],
        acc_mps2: [7.0, 8.0, 9.0],
        att_rad: [0.1, 0.2, 0.3],
        wind_mps: [-1.0, 0.5, 0.0],
        cmd_applied: [0.2, 0.05, -0.05, 0.3],
    });
}

#[test]
fn estimator_and_reference_messages_round_trip() {
    round_trip(FlatState {
        header: header(3, 30_000_000),
        pos_m: [1.0, 2.0, 3.0],
        vel_mps: [0.0, 0.1, 0.2],
        acc_mps2: [0.3, 0.4, 0.0],
        yaw_rad: -0.7,
        meas_seq: 42,
        published_wall_ns: 1_765_000_000_000_000_000,
    });
    round_trip(sample_window());
}

#[test]
fn controller_and_clock_messages_round_trip() {
    round_trip(Command {
        header: header(4, 40_000_000),
        tick: 4,
        zd_cmd_mps: 0.5,
        phi_cmd_rad: -0.1,
        theta_cmd_rad: 0.2,
        psid_cmd_radps: 0.0,
        mode: MODE_SHIFTED_PLAN,
        flat_published_wall_ns: 1,
        published_wall_ns: 2,
    });
    round_trip(ControllerDiag {
        header: header(5, 50_000_000),
        tick: 5,
        status: STATUS_ALMOST_SOLVED,
        iterations: 17,
        active_bounds: 2,
        fallback_count: 1,
        cost: 12.5,
        predicted_pos_m: [0.1, 0.2, 0.3],
        ..Default::default()
    });
    round_trip(Timing {
        header: header(6, 60_000_000),
        tick: 6,
        solve_time_ns: 123_456,
    });
    round_trip(Clock {
        header: header(7, 70_000_000),
        tick: 7,
        phase: PHASE_END,
    });
}

#[test]
fn a_full_reference_window_round_trips() {
    let mut w = sample_window();
    w.len = MAX_REF_POINTS as u32;
    for (i, p) in w.points.iter_mut().enumerate() {
        p.pos_m = [i as f64, 0.5 * i as f64, 1.0];
        p.yaw_rate_radps = -(i as f64);
    }
    round_trip(w);
    assert_eq!(w.valid().len(), MAX_REF_POINTS);
}

fn clock_golden() -> (Clock, Vec<u8>) {
    let msg = Clock {
        header: header(3, 300_000_000),
        tick: 3,
        phase: PHASE_END,
    };
    #[rustfmt::skip]
    let bytes = vec![
        0x00, 0x01, 0x00, 0x00,                         // CDR_LE encapsulation
        0x03, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, // header.seq = 3            @0
        0x00, 0xa3, 0xe1, 0x11, 0x00, 0x00, 0x00, 0x00, // header.stamp_ns = 0x11e1a300 @8
        0x03, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, // tick = 3                  @16
        0x01,                                           // phase = PHASE_END         @24
    ];
    (msg, bytes)
}

fn command_golden() -> (Command, Vec<u8>) {
    let msg = Command {
        header: header(2, 200_000_000),
        tick: 2,
        zd_cmd_mps: 0.5,
        phi_cmd_rad: -0.25,
        theta_cmd_rad: 1.0,
        psid_cmd_radps: -2.0,
        mode: MODE_HOVER,
        flat_published_wall_ns: 0x0102_0304_0506_0708,
        published_wall_ns: 3,
    };
    #[rustfmt::skip]
    let bytes = vec![
        0x00, 0x01, 0x00, 0x00,                         // CDR_LE encapsulation
        0x02, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, // header.seq = 2            @0
        0x00, 0xc2, 0xeb, 0x0b, 0x00, 0x00, 0x00, 0x00, // header.stamp_ns = 0x0bebc200 @8
        0x02, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, // tick = 2                  @16
        0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0xe0, 0x3f, // zd = 0.5 (0x3fe0...)      @24
        0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0xd0, 0xbf, // phi = -0.25 (0xbfd0...)   @32
        0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0xf0, 0x3f, // theta = 1.0 (0x3ff0...)   @40
        0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0xc0, // psid = -2.0 (0xc000...)   @48
        0x02,                                           // mode = MODE_HOVER         @56
        0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00,       // padding to 8              @57
        0x08, 0x07, 0x06, 0x05, 0x04, 0x03, 0x02, 0x01, // flat_published_wall_ns    @64
        0x03, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, // published_wall_ns = 3     @72
    ];
    (msg, bytes)
}

/// Not required by the protocol note, but it pins the alignment rule: a u32 after a u8 is
/// padded to offset 28.
fn diag_golden() -> (ControllerDiag, Vec<u8>) {
    let msg = ControllerDiag {
        header: header(1, 1),
        tick: 9,
        status: STATUS_CLOSED_FORM,
        iterations: 0x0102_0304,
        active_bounds: 2,
        fallback_count: 1,
        cost: 1.0,
        predicted_pos_m: [0.5, -0.25, 1.0],
        failure: 3,
        failure_axis: 2,
        solver_status: 7,
    };
    #[rustfmt::skip]
    let bytes = vec![
        0x00, 0x01, 0x00, 0x00,                         // CDR_LE encapsulation
        0x01, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, // header.seq = 1            @0
        0x01, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, // header.stamp_ns = 1       @8
        0x09, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, // tick = 9                  @16
        0x03, 0x00, 0x00, 0x00,                         // status = 3, 3 padding     @24
        0x04, 0x03, 0x02, 0x01,                         // iterations                @28
        0x02, 0x00, 0x00, 0x00,                         // active_bounds = 2         @32
        0x01, 0x00, 0x00, 0x00,                         // fallback_count = 1        @36
        0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0xf0, 0x3f, // cost = 1.0                @40
        0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0xe0, 0x3f, // predicted_pos_m[0] = 0.5  @48
        0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0xd0, 0xbf, // predicted_pos_m[1] = -0.25 @56
        0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0xf0, 0x3f, // predicted_pos_m[2] = 1.0  @64
        0x03, 0x02, 0x07,                               // failure, axis, status     @72
    ];
    (msg, bytes)
}

#[test]
fn clock_matches_golden_bytes() {
    let (msg, bytes) = clock_golden();
    assert_eq!(encode(&msg), bytes);
    assert_eq!(decode::<Clock>(&bytes), Ok(msg));
}

#[test]
fn command_matches_golden_bytes() {
    let (msg, bytes) = command_golden();
    assert_eq!(encode(&msg), bytes);
    assert_eq!(decode::<Command>(&bytes), Ok(msg));
}

#[test]
fn controller_diag_matches_golden_bytes() {
    let (msg, bytes) = diag_golden();
    assert_eq!(encode(&msg), bytes);
    assert_eq!(decode::<ControllerDiag>(&bytes), Ok(msg));
}

#[test]
fn encode_into_reuses_the_buffer() {
    let (msg, bytes) = command_golden();
    let mut buf = vec![0xff; 300];
    encode_into(&msg, &mut buf).expect("encodes");
    assert_eq!(buf, bytes);
}

#[test]
fn empty_input_is_a_bad_encapsulation() {
    assert_eq!(
        decode::<Clock>(&[]),
        Err(MsgError::BadEncapsulation { found: vec![] })
    );
    assert_eq!(
        decode::<Clock>(&[0x00, 0x01]),
        Err(MsgError::BadEncapsulation {
            found: vec![0x00, 0x01]
        })
    );
}

#[test]
fn big_endian_and_other_encapsulations_are_rejected() {
    let (_, mut bytes) = clock_golden();
    for header in [
        [0x00, 0x00, 0x00, 0x00],
        [0x00, 0x03, 0x00, 0x00],
        [0x00, 0x01, 0x00, 0x01],
    ] {
        bytes[..4].copy_from_slice(&header);
        assert_eq!(
            decode::<Clock>(&bytes),
            Err(MsgError::BadEncapsulation {
                found: header.to_vec()
            })
        );
    }
}

#[test]
fn truncated_payload_is_malformed() {
    let (_, bytes) = command_golden();
    for len in [4, 5, 12, 20, bytes.len() - 1] {
        match decode::<Command>(&bytes[..len]) {
            Err(MsgError::Malformed { type_name, .. }) => {
                assert_eq!(type_name, "flatflow_msgs/msg/Command")
            }
            other => panic!("cut at {len}: expected Malformed, got {other:?}"),
        }
    }
}

#[test]
fn trailing_garbage_is_rejected() {
    let (_, bytes) = clock_golden();
    let with = |extra: &[u8]| [&bytes[..], extra].concat();
    let err = |extra| MsgError::TrailingBytes {
        type_name: "flatflow_msgs/msg/Clock",
        extra,
    };
    assert_eq!(decode::<Clock>(&with(&[0xde, 0xad])), Err(err(2)));
    assert_eq!(decode::<Clock>(&with(&[0x00, 0x00, 0x01])), Err(err(3)));
    // Up to 7 zero bytes are end padding, more is garbage.
    assert!(decode::<Clock>(&with(&[0; 7])).is_ok());
    assert_eq!(decode::<Clock>(&with(&[0; 8])), Err(err(8)));
}

#[test]
fn nan_is_rejected_with_its_index() {
    let (mut msg, _) = command_golden();
    msg.phi_cmd_rad = f64::NAN;
    match decode::<Command>(&encode(&msg)) {
        Err(MsgError::NonFinite {
            type_name,
            index: 1,
            value,
        }) => {
            assert_eq!(type_name, Command::TYPE_NAME);
            assert!(value.is_nan());
        }
        other => panic!("expected NonFinite at 1, got {other:?}"),
    }
}

#[test]
fn infinity_is_rejected_with_its_index() {
    let mut state = TrueState::default();
    state.wind_mps[2] = f64::NEG_INFINITY;
    assert_eq!(
        decode::<TrueState>(&encode(&state)),
        Err(MsgError::NonFinite {
            type_name: TrueState::TYPE_NAME,
            index: 14,
            value: f64::NEG_INFINITY
        })
    );
    let mut w = sample_window();
    w.points[MAX_REF_POINTS - 1].yaw_rate_radps = f64::INFINITY;
    assert!(matches!(
        decode::<ReferenceWindow>(&encode(&w)),
        Err(MsgError::NonFinite { index, .. }) if index == 1 + 14 * MAX_REF_POINTS - 1
    ));
}

#[test]
fn decode_any_skips_the_finiteness_check() {
    let (mut msg, _) = command_golden();
    msg.zd_cmd_mps = f64::INFINITY;
    let back: Command = decode_any(&encode(&msg), Command::TYPE_NAME).expect("decodes");
    assert_eq!(back, msg);
}

/// The window's fast check agrees with the full float list wherever the bad value sits.
#[test]
fn the_window_fast_check_finds_a_bad_value_in_every_field() {
    let clean = sample_window();
    assert!(clean.all_finite() && clean.first_non_finite().is_none());
    let n = clean.floats().len();
    assert_eq!(n, 1 + 14 * MAX_REF_POINTS);
    // Every field of the first and a middle point, plus dt_s: poke, compare, restore.
    for target in (0..=28).chain([1 + 14 * 60 + 9]) {
        let mut w = clean;
        set_float(&mut w, target, f64::NAN);
        assert!(
            w.floats()[target].is_nan(),
            "set_float follows the floats() order"
        );
        assert!(!w.all_finite(), "field {target}");
        let (index, value) = w.first_non_finite().expect("found");
        assert_eq!(index, target);
        assert!(value.is_nan());
    }
}

/// Sets the float at `index` of [`Message::floats`]' order (dt_s, then 14 per point).
fn set_float(w: &mut ReferenceWindow, index: usize, v: f64) {
    if index == 0 {
        w.dt_s = v;
        return;
    }
    let (p, f) = ((index - 1) / 14, (index - 1) % 14);
    let pt = &mut w.points[p];
    match f {
        0..=2 => pt.pos_m[f] = v,
        3..=5 => pt.vel_mps[f - 3] = v,
        6..=8 => pt.acc_mps2[f - 6] = v,
        9..=11 => pt.jerk_mps3[f - 9] = v,
        12 => pt.yaw_rad = v,
        _ => pt.yaw_rate_radps = v,
    }
}
