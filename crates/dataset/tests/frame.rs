//! Spot frames: PGM and PNG round trips at both bit depths, the exact PGM bytes, and decoders
//! that refuse what they should and never panic.

use proptest::prelude::*;
use tscal_dataset::frame::{FrameError, GreyFrame};

fn frame_strategy() -> impl Strategy<Value = GreyFrame> {
    (1u32..20, 1u32..20, prop_oneof![Just(8u8), Just(12u8)]).prop_flat_map(|(w, h, depth)| {
        let max = (1u16 << depth) - 1;
        proptest::collection::vec(0..=max, (w * h) as usize).prop_map(move |pixels| {
            GreyFrame::from_pixels(w, h, depth, pixels).expect("values within the depth")
        })
    })
}

#[test]
fn a_12_bit_pgm_is_written_as_netpbm_specifies() {
    let frame = GreyFrame::from_pixels(2, 1, 12, vec![4095, 258]).expect("valid");
    assert_eq!(
        frame.encode_pgm(),
        b"P5\n2 1\n4095\n\x0f\xff\x01\x02".to_vec()
    );
}

#[test]
fn values_above_the_depth_are_refused() {
    assert!(matches!(
        GreyFrame::from_pixels(1, 1, 8, vec![256]),
        Err(FrameError::ValueTooLarge {
            value: 256,
            bit_depth: 8
        })
    ));
    let sixteen_bit = GreyFrame::from_pixels(1, 1, 12, vec![4095])
        .expect("valid")
        .encode_png();
    let mut png = sixteen_bit.expect("encodes");
    // A 12-bit PNG read as 8-bit is refused (its samples are 16-bit).
    assert!(GreyFrame::decode_png(&png, 8).is_err());
    png.truncate(png.len() / 2);
    assert!(GreyFrame::decode_png(&png, 12).is_err());
}

#[test]
fn a_pgm_of_another_depth_is_refused() {
    let pgm = GreyFrame::new(3, 2, 8).expect("valid").encode_pgm();
    assert!(matches!(
        GreyFrame::decode_pgm(&pgm, 12),
        Err(FrameError::Pgm(_))
    ));
    let mut comment = b"P5\n# a comment\n3 2\n255\n".to_vec();
    comment.extend_from_slice(&[0; 6]);
    assert_eq!(
        GreyFrame::decode_pgm(&comment, 8)
            .expect("comments allowed")
            .width_px(),
        3
    );
}

proptest! {
    #[test]
    fn pgm_round_trips(frame in frame_strategy()) {
        let back = GreyFrame::decode_pgm(&frame.encode_pgm(), frame.bit_depth()).expect("own output");
        prop_assert_eq!(back, frame);
    }

    #[test]
    fn png_round_trips(frame in frame_strategy()) {
        let bytes = frame.encode_png().expect("encodes");
        let back = GreyFrame::decode_png(&bytes, frame.bit_depth()).expect("own output");
        prop_assert_eq!(back, frame);
    }

    #[test]
    fn decoders_never_panic(bytes in proptest::collection::vec(any::<u8>(), 0..256), depth in prop_oneof![Just(8u8), Just(12u8)]) {
        let _ = GreyFrame::decode_pgm(&bytes, depth);
        let _ = GreyFrame::decode_png(&bytes, depth);
        let mut pgm = b"P5 4 4 255 ".to_vec();
        pgm.extend_from_slice(&bytes);
        let _ = GreyFrame::decode_pgm(&pgm, depth);
    }
}
