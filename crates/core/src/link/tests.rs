extern crate std;

use std::vec::Vec;

use nalgebra::{Matrix3, Rotation3, Unit, Vector3};
use proptest::prelude::*;
use serde::de::DeserializeOwned;

use super::*;
use crate::calibration::BLOB_LEN;
use crate::camera::Pixel;
use crate::inclinometer::Tilt;
use crate::station::StationAngles;

/// CRC-32/ISO-HDLC, declared here again so the tests do not trust the module's constant.
const TEST_CRC: Crc<u32> = Crc::<u32>::new(&crc::CRC_32_ISO_HDLC);

fn encoded<M: Serialize>(frame: &Frame<M>) -> Vec<u8> {
    let mut buf = [0u8; MAX_ENCODED_LEN];
    encode(frame, &mut buf)
        .expect("every link message fits MAX_ENCODED_LEN")
        .to_vec()
}

fn decode_all<M: DeserializeOwned>(
    bytes: &[u8],
) -> (Vec<Result<Frame<M>, LinkError>>, DecoderStats) {
    let mut decoder = Decoder::<M>::new();
    let results = decoder.feed(bytes).collect();
    (results, decoder.stats())
}

fn hex(bytes: &[u8]) -> std::string::String {
    bytes.iter().map(|b| std::format!("{b:02x}")).collect()
}

/// Builds a frame by hand from a body: body ++ CRC LE, stuffed, between delimiters.
fn framed(body: &[u8]) -> Vec<u8> {
    let mut raw = body.to_vec();
    raw.extend_from_slice(&TEST_CRC.checksum(body).to_le_bytes());
    let mut out = std::vec![0u8; corncobs::max_encoded_len(raw.len()) + 1];
    let len = corncobs::encode_buf(&raw, &mut out[1..]);
    out.truncate(1 + len);
    out
}

// ---- strategies -------------------------------------------------------------------------

/// Floats of every class but NaN (NaN ≠ NaN would make equality useless).
fn float() -> impl Strategy<Value = f64> {
    use proptest::num::f64::{INFINITE, NEGATIVE, NORMAL, POSITIVE, SUBNORMAL, ZERO};
    POSITIVE | NEGATIVE | NORMAL | SUBNORMAL | ZERO | INFINITE
}

fn flags() -> impl Strategy<Value = StatusFlags> {
    any::<u16>().prop_map(StatusFlags::from_bits)
}

fn observation() -> impl Strategy<Value = Observation> {
    (
        any::<u64>(),
        (
            float(),
            float(),
            float(),
            any::<u16>(),
            any::<u16>(),
            any::<u16>(),
            any::<u16>(),
        ),
        float(),
        float(),
        flags(),
    )
        .prop_map(
            |(
                t_us,
                (u, v, energy, peak, saturated_px, window_width, window_height),
                eta,
                mu,
                flags,
            )| {
                Observation {
                    t_us,
                    spot: SpotSummary {
                        centroid: Pixel { u, v },
                        energy,
                        peak,
                        saturated_px,
                        window_width,
                        window_height,
                    },
                    tilt: Tilt { eta, mu },
                    flags,
                }
            },
        )
}

fn attitude() -> impl Strategy<Value = Attitude> {
    (
        any::<u64>(),
        any::<u32>(),
        prop::array::uniform4(float()),
        prop::array::uniform4(float()),
        prop::array::uniform3(float()),
    )
        .prop_map(
            |(t_us, station_seq, [w, x, y, z], [yaw, pitch, roll, wahba_loss], [a, b, c])| {
                Attitude {
                    t_us,
                    station_seq,
                    t_from_c: AttitudeQuaternion { w, x, y, z },
                    yaw,
                    pitch,
                    roll,
                    wahba_loss,
                    quality: AttitudeQuality {
                        beam_residual: a,
                        up_residual: b,
                        beam_up_angle: c,
                    },
                }
            },
        )
}

fn status() -> impl Strategy<Value = Status> {
    (
        any::<u64>(),
        prop::sample::select(StatusCode::ALL.to_vec()),
        flags(),
        any::<Option<u32>>(),
    )
        .prop_map(|(t_us, code, flags, reply_to)| Status {
            t_us,
            code,
            flags,
            reply_to,
        })
}

fn raw_window() -> impl Strategy<Value = RawWindow> {
    (1..=MAX_WINDOW_SIDE, 1..=MAX_WINDOW_SIDE).prop_flat_map(|(width, height)| {
        let count = usize::from(width) * usize::from(height);
        (
            any::<u64>(),
            any::<u16>(),
            any::<u16>(),
            prop::collection::vec(any::<u8>(), count),
        )
            .prop_map(move |(t_us, u, v, pixels)| {
                RawWindow::new(t_us, u, v, width, height, &pixels).unwrap()
            })
    })
}

fn blob() -> impl Strategy<Value = CalibrationBlob> {
    prop::collection::vec(any::<u8>(), 0..=BLOB_LEN).prop_map(|bytes| ByteBuf::new(&bytes).unwrap())
}

fn sensor_message() -> impl Strategy<Value = SensorMessage> {
    prop_oneof![
        observation().prop_map(SensorMessage::Observation),
        attitude().prop_map(SensorMessage::Attitude),
        status().prop_map(SensorMessage::Status),
        raw_window().prop_map(SensorMessage::RawWindow),
        blob().prop_map(SensorMessage::Calibration),
    ]
}

fn command() -> impl Strategy<Value = Command> {
    prop::sample::select(std::vec![
        Command::Ping,
        Command::StartStreaming,
        Command::StopStreaming,
        Command::RequestRawWindow,
        Command::ReadCalibration,
        Command::Reset,
    ])
}

fn host_message() -> impl Strategy<Value = HostMessage> {
    prop_oneof![
        (any::<u64>(), float(), float()).prop_map(|(t_us, hz, v)| HostMessage::StationReading(
            StationReading {
                t_us,
                angles: StationAngles { hz, v },
            }
        )),
        blob().prop_map(HostMessage::CalibrationUpload),
        command().prop_map(HostMessage::Command),
    ]
}

fn sensor_frame() -> impl Strategy<Value = SensorFrame> {
    (any::<u32>(), sensor_message()).prop_map(|(seq, msg)| Frame { seq, msg })
}

fn host_frame() -> impl Strategy<Value = HostFrame> {
    (any::<u32>(), host_message()).prop_map(|(seq, msg)| Frame { seq, msg })
}

// ---- round trips, corruption, resynchronisation --------------------------------------------

/// Checks that flipping `bit` of the encoded `frame` yields no frame, and that a good frame
/// sent after it is received.
fn check_flipped_bit<M>(frame: &Frame<M>, bit: usize) -> Result<(), TestCaseError>
where
    M: Serialize + DeserializeOwned + PartialEq + Copy + core::fmt::Debug,
{
    let mut bytes = encoded(frame);
    let bit = bit % (bytes.len() * 8);
    bytes[bit / 8] ^= 1 << (bit % 8);
    let (results, _) = decode_all::<M>(&bytes);
    prop_assert!(results.iter().all(Result::is_err), "bit {bit}: {results:?}");

    bytes.extend_from_slice(&encoded(frame));
    let (results, _) = decode_all::<M>(&bytes);
    prop_assert_eq!(results.iter().filter(|r| r.is_ok()).count(), 1);
    prop_assert_eq!(results.last(), Some(&Ok(*frame)));
    Ok(())
}

/// Checks that `garbage` followed by `frame` yields exactly `frame`, and that every rejected
/// frame was counted.
fn check_resync<M>(garbage: &[u8], frame: &Frame<M>) -> Result<(), TestCaseError>
where
    M: Serialize + DeserializeOwned + PartialEq + Copy + core::fmt::Debug,
{
    let mut bytes = garbage.to_vec();
    bytes.extend_from_slice(&encoded(frame));
    let (results, stats) = decode_all::<M>(&bytes);
    let good: Vec<_> = results.iter().filter_map(|r| r.as_ref().ok()).collect();
    prop_assert_eq!(good, std::vec![frame]);
    let counted = stats.frames
        + stats.crc_errors
        + stats.cobs_errors
        + stats.oversize_frames
        + stats.malformed_frames;
    prop_assert_eq!(counted as usize, results.len());
    Ok(())
}

proptest! {
    // The decoder is a parser of untrusted bytes: fuzz it longer than the default 256 cases.
    #![proptest_config(ProptestConfig::with_cases(tscal_testkit::cases(2000)))]

    #[test]
    fn sensor_decoder_resynchronises_after_garbage(
        garbage in prop::collection::vec(any::<u8>(), 0..3000),
        frame in sensor_frame(),
    ) {
        check_resync(&garbage, &frame)?;
    }

    #[test]
    fn host_decoder_resynchronises_after_garbage(
        garbage in prop::collection::vec(any::<u8>(), 0..3000),
        frame in host_frame(),
    ) {
        check_resync(&garbage, &frame)?;
    }

    #[test]
    fn resynchronises_after_sparse_garbage(
        // Few zeros: long runs that overflow the buffer or look like COBS.
        garbage in prop::collection::vec(prop::sample::select(std::vec![0u8, 1, 2, 0xFE, 0xFF, 0x42]), 0..2500),
        frame in sensor_frame(),
    ) {
        check_resync(&garbage, &frame)?;
    }

    #[test]
    fn valid_crc_over_random_bodies_never_panics(body in prop::collection::vec(any::<u8>(), 0..1100)) {
        // Random bodies with a correct CRC reach postcard: a frame or `Malformed`, never a panic.
        let (results, _) = decode_all::<SensorMessage>(&framed(&body));
        prop_assert_eq!(results.len(), 1);
        let (results, _) = decode_all::<HostMessage>(&framed(&body));
        prop_assert_eq!(results.len(), 1);
    }
}

proptest! {
    #[test]
    fn sensor_frames_round_trip(frame in sensor_frame()) {
        let (results, stats) = decode_all::<SensorMessage>(&encoded(&frame));
        prop_assert_eq!(results, std::vec![Ok(frame)]);
        prop_assert_eq!(stats.frames, 1);
    }

    #[test]
    fn host_frames_round_trip(frame in host_frame()) {
        let (results, _) = decode_all::<HostMessage>(&encoded(&frame));
        prop_assert_eq!(results, std::vec![Ok(frame)]);
    }

    #[test]
    fn byte_by_byte_equals_slices(frames in prop::collection::vec(sensor_frame(), 1..4), split in any::<prop::sample::Index>()) {
        let bytes: Vec<u8> = frames.iter().flat_map(encoded).collect();
        let at = split.index(bytes.len());
        let mut decoder = Decoder::<SensorMessage>::new();
        let mut by_slices: Vec<_> = decoder.feed(&bytes[..at]).collect();
        by_slices.extend(decoder.feed(&bytes[at..]));
        let mut decoder = Decoder::<SensorMessage>::new();
        let by_bytes: Vec<_> = bytes.iter().filter_map(|&b| decoder.push(b)).collect();
        prop_assert_eq!(&by_slices, &by_bytes);
        prop_assert_eq!(by_bytes, frames.into_iter().map(Ok).collect::<Vec<_>>());
    }

    #[test]
    fn a_flipped_bit_in_a_sensor_frame_is_rejected(frame in sensor_frame(), bit in any::<usize>()) {
        check_flipped_bit(&frame, bit)?;
    }

    #[test]
    fn a_flipped_bit_in_a_host_frame_is_rejected(frame in host_frame(), bit in any::<usize>()) {
        check_flipped_bit(&frame, bit)?;
    }

    #[test]
    fn resynchronises_after_a_truncated_frame(frame in sensor_frame(), next in sensor_frame(), cut in any::<prop::sample::Index>()) {
        let first = encoded(&frame);
        // Cut at least the last stuffed byte: a frame missing only its trailing delimiter is
        // still whole, as the next frame's leading delimiter ends it.
        let garbage = &first[..cut.index(first.len() - 1)];
        check_resync(garbage, &next)?;
    }

    #[test]
    fn quaternion_round_trip(rotation_vector in prop::array::uniform3(-3.1..3.1f64)) {
        let t_from_c = *Rotation3::new(Vector3::from(rotation_vector)).matrix();
        let q = AttitudeQuaternion::from_rotation(&t_from_c);
        prop_assert!(q.w >= 0.0);
        prop_assert!(((q.w * q.w + q.x * q.x + q.y * q.y + q.z * q.z) - 1.0).abs() < 1e-15);
        // Rounding only: 1.9e-15 was the worst entry over 200 000 rotations.
        prop_assert!((q.to_rotation() - t_from_c).amax() < 4e-15);
    }
}

// ---- fixed cases ----------------------------------------------------------------------------

#[test]
fn crc_is_crc32_iso_hdlc() {
    assert_eq!(FRAME_CRC.checksum(b"123456789"), 0xCBF4_3926);
}

#[test]
fn ping_frame_is_the_documented_bytes() {
    // Body: seq 7, HostMessage tag 2 (Command), Command tag 0 (Ping).
    let frame = Frame {
        seq: 7,
        msg: HostMessage::Command(Command::Ping),
    };
    assert_eq!(encoded(&frame), framed(&[0x07, 0x02, 0x00]));
}

#[test]
fn status_code_is_its_u16_on_the_wire() {
    let frame = Frame {
        seq: 1,
        msg: SensorMessage::Status(Status {
            t_us: 2,
            code: StatusCode::CalibrationBadCrc,
            flags: StatusFlags::CALIBRATED.union(StatusFlags::STREAMING),
            reply_to: Some(300),
        }),
    };
    // seq 01, tag 02, t_us 02, code 0x0605 = varint 85 0c, flags 03, Some 01, 300 = varint ac 02.
    let body = [0x01, 0x02, 0x02, 0x85, 0x0c, 0x03, 0x01, 0xac, 0x02];
    assert_eq!(encoded(&frame), framed(&body));
}

#[test]
fn unknown_status_code_is_malformed() {
    let body = [0x05, 0x02, 0x02, 0xff, 0x7f, 0x00, 0x00];
    let (results, stats) = decode_all::<SensorMessage>(&framed(&body));
    assert_eq!(results, [Err(LinkError::Malformed { seq: Some(5) })]);
    assert_eq!(stats.malformed_frames, 1);
}

#[test]
fn unknown_command_is_malformed_with_its_seq() {
    // Command tag 6 does not exist.
    let (results, _) = decode_all::<HostMessage>(&framed(&[0x09, 0x02, 0x06]));
    assert_eq!(results, [Err(LinkError::Malformed { seq: Some(9) })]);
    assert_eq!(
        StatusCode::from(results[0].unwrap_err()),
        StatusCode::UnknownMessage
    );
}

#[test]
fn trailing_bytes_are_malformed() {
    let (results, _) = decode_all::<HostMessage>(&framed(&[0x09, 0x02, 0x00, 0x00]));
    assert_eq!(results, [Err(LinkError::Malformed { seq: Some(9) })]);
}

#[test]
fn raw_window_with_wrong_pixel_count_is_malformed() {
    // seq 0, tag 3, t_us 0, origin 0 0, 2×2 px, but 3 pixels.
    let body = [
        0x00, 0x03, 0x00, 0x00, 0x00, 0x02, 0x02, 0x03, 0x10, 0x20, 0x30,
    ];
    let (results, _) = decode_all::<SensorMessage>(&framed(&body));
    assert_eq!(results, [Err(LinkError::Malformed { seq: Some(0) })]);
}

#[test]
fn oversize_frame_is_skipped_and_counted() {
    let mut bytes = std::vec![0x55u8; MAX_STUFFED_LEN + 1];
    bytes.push(0);
    let good = Frame {
        seq: 1,
        msg: HostMessage::Command(Command::Reset),
    };
    bytes.extend_from_slice(&encoded(&good));
    let (results, stats) = decode_all::<HostMessage>(&bytes);
    assert_eq!(results, [Err(LinkError::Oversize), Ok(good)]);
    assert_eq!(stats.oversize_frames, 1);
    assert_eq!(stats.frames, 1);
}

#[test]
fn frame_of_exactly_the_buffer_is_accepted() {
    // The longest possible body, all 0xFF so COBS adds its maximal overhead.
    let window = RawWindow::new(
        u64::MAX,
        u16::MAX,
        u16::MAX,
        32,
        32,
        &[0xFF; MAX_WINDOW_PIXELS],
    )
    .unwrap();
    let frame = Frame {
        seq: u32::MAX,
        msg: SensorMessage::RawWindow(window),
    };
    assert_eq!(postcard::to_allocvec(&frame).unwrap().len(), MAX_BODY_LEN);
    let bytes = encoded(&frame);
    assert!(bytes.len() <= MAX_ENCODED_LEN);
    assert_eq!(decode_all::<SensorMessage>(&bytes).0, [Ok(frame)]);
}

#[test]
fn cobs_error_and_short_frames_are_counted() {
    // 05 says four data bytes follow, only one does: truncated COBS.
    let (results, stats) = decode_all::<SensorMessage>(&[0x00, 0x05, 0x11, 0x00]);
    assert_eq!(results, [Err(LinkError::Cobs)]);
    assert_eq!(stats.cobs_errors, 1);
    // 04 11 22 33: three bytes, no room for a CRC.
    let (results, stats) = decode_all::<SensorMessage>(&[0x04, 0x11, 0x22, 0x33, 0x00]);
    assert_eq!(results, [Err(LinkError::TooShort { len: 3 })]);
    assert_eq!(stats.crc_errors, 1);
}

#[test]
fn empty_frames_are_ignored() {
    let (results, stats) = decode_all::<SensorMessage>(&[0, 0, 0, 0]);
    assert!(results.is_empty());
    assert_eq!(stats, DecoderStats::default());
}

#[test]
fn buffer_too_small_is_an_error() {
    let frame = Frame {
        seq: 0,
        msg: HostMessage::Command(Command::Ping),
    };
    let mut buf = [0u8; 8];
    assert_eq!(
        encode(&frame, &mut buf),
        Err(LinkError::BufferTooSmall {
            needed: 10,
            available: 8
        })
    );
}

#[test]
fn raw_window_checks_its_size() {
    assert_eq!(
        RawWindow::new(0, 0, 0, 0, 4, &[]),
        Err(RawWindowError::BadSize {
            width: 0,
            height: 4
        })
    );
    assert_eq!(
        RawWindow::new(0, 0, 0, 33, 1, &[0; 33]),
        Err(RawWindowError::BadSize {
            width: 33,
            height: 1
        })
    );
    assert_eq!(
        RawWindow::new(0, 0, 0, 2, 2, &[0; 3]),
        Err(RawWindowError::PixelCount {
            width: 2,
            height: 2,
            pixels: 3
        })
    );
}

#[test]
fn quaternion_convention_is_active_hamilton() {
    // 90° about z: t_from_c maps x_c onto y_t.
    let axis = Unit::new_normalize(Vector3::z());
    let t_from_c = *Rotation3::from_axis_angle(&axis, core::f64::consts::FRAC_PI_2).matrix();
    let q = AttitudeQuaternion::from_rotation(&t_from_c);
    let half = core::f64::consts::FRAC_1_SQRT_2;
    assert!(
        (q.w - half).abs() < 1e-15 && (q.z - half).abs() < 1e-15,
        "{q:?}"
    );
    assert!(q.x.abs() < 1e-15 && q.y.abs() < 1e-15, "{q:?}");
    let x_in_t = q.to_rotation() * Vector3::x();
    assert!((x_in_t - Vector3::y()).amax() < 1e-15);
    // The 180° case picks w = 0 and stays a rotation.
    let flip = Matrix3::new(1.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, -1.0);
    assert!((AttitudeQuaternion::from_rotation(&flip).to_rotation() - flip).amax() < 1e-15);
}

#[test]
fn status_codes_are_unique_and_round_trip() {
    for (i, code) in StatusCode::ALL.iter().enumerate() {
        assert_eq!(StatusCode::from_code(code.code()), Some(*code));
        assert!(
            StatusCode::ALL[..i]
                .iter()
                .all(|other| other.code() != code.code())
        );
    }
    assert_eq!(StatusCode::from_code(0x0706), None);
}

#[test]
fn centroid_errors_map_to_their_codes() {
    use crate::centroid::CentroidError;
    let centre = Pixel { u: 10.0, v: 20.0 };
    let cases = [
        (
            CentroidError::NoSpot {
                col: 0,
                row: 0,
                peak_adu: 3,
                background_adu: 2.0,
                noise_adu: 1.0,
                core_pixels: 0,
            },
            0x0101,
        ),
        (
            CentroidError::TwoSpots {
                first: centre,
                second_col: 1,
                second_row: 2,
            },
            0x0102,
        ),
        (
            CentroidError::Saturated {
                centre,
                saturated_pixels: 9,
                allowed: 2,
            },
            0x0103,
        ),
        (
            CentroidError::WindowClipped {
                centre_col: 1,
                centre_row: 1,
                half_window_px: 8,
                width: 64,
                height: 64,
            },
            0x0104,
        ),
        (
            CentroidError::ZeroSize {
                width: 0,
                height: 4,
            },
            0x0105,
        ),
        (
            CentroidError::StrideTooSmall {
                stride: 3,
                width: 4,
            },
            0x0105,
        ),
        (CentroidError::SliceTooShort { len: 3, needed: 4 }, 0x0105),
        (
            CentroidError::InvalidConfig {
                field: "threshold",
                reason: "negative",
            },
            0x0105,
        ),
        (
            CentroidError::ImageSmallerThanWindow {
                width: 4,
                height: 4,
                window_side_px: 17,
            },
            0x0105,
        ),
        (
            CentroidError::SpotLargerThanWindow {
                centre,
                ring_fraction: 0.5,
            },
            0x0106,
        ),
    ];
    for (error, code) in cases {
        assert_eq!(StatusCode::from(error).code(), code, "{error:?}");
    }
}

#[test]
fn core_errors_map_to_their_codes() {
    use crate::camera::UnprojectError;
    use crate::inclinometer::{InclinometerError, TiltAxis};
    use crate::wahba::WahbaError;
    let out_of_range = InclinometerError::OutOfRange {
        axis: TiltAxis::X,
        value_rad: 0.3,
        range_rad: 0.26,
    };
    let cases = [
        (StatusCode::from(out_of_range), 0x0201),
        (InclinometerError::Inconsistent.into(), 0x0202),
        (
            InclinometerError::NotFinite { axis: TiltAxis::Y }.into(),
            0x0203,
        ),
        (InclinometerError::UpsideDown.into(), 0x0205),
        (
            UnprojectError::OutsideInvertibleRadius {
                distorted_radius: 1.0,
                max_distorted_radius: 0.5,
            }
            .into(),
            0x0301,
        ),
        (UnprojectError::InvalidIntrinsics.into(), 0x0302),
        (UnprojectError::NotFinite.into(), 0x0303),
        (WahbaError::ParallelObservations.into(), 0x0401),
        (WahbaError::TooFewObservations { count: 1 }.into(), 0x0402),
        (WahbaError::DegenerateVector { index: 0 }.into(), 0x0402),
        (WahbaError::InvalidWeight { index: 1 }.into(), 0x0402),
        (WahbaError::SvdFailed.into(), 0x0403),
        (
            LinkError::Crc {
                stored: 0,
                computed: 1,
            }
            .into(),
            0x0702,
        ),
        (LinkError::TooShort { len: 2 }.into(), 0x0702),
        (LinkError::Cobs.into(), 0x0703),
        (LinkError::Oversize.into(), 0x0704),
    ];
    for (status, code) in cases {
        assert_eq!(status.code(), code, "{status}");
    }
}

#[test]
fn blob_errors_map_to_their_codes() {
    use crate::calibration::{BlobError, CalibrationError};
    let cases = [
        (BlobError::Length { found: 3 }, 0x0602),
        (BlobError::LengthField { found: 3 }, 0x0602),
        (BlobError::BadMagic { found: [0; 4] }, 0x0603),
        (BlobError::UnsupportedVersion { found: 2 }, 0x0604),
        (
            BlobError::BadCrc {
                stored: 0,
                computed: 1,
            },
            0x0605,
        ),
        (
            BlobError::InvalidRecord(CalibrationError::NonFinite { field: "x" }),
            0x0606,
        ),
        (
            BlobError::InvalidRecord(CalibrationError::NotOrthonormal { max_deviation: 1.0 }),
            0x0607,
        ),
        (
            BlobError::InvalidRecord(CalibrationError::ImproperRotation { determinant: -1.0 }),
            0x0607,
        ),
        (
            BlobError::InvalidRecord(CalibrationError::OutOfRange {
                field: "x",
                value: 0.0,
            }),
            0x0608,
        ),
    ];
    for (error, code) in cases {
        assert_eq!(StatusCode::from(error).code(), code, "{error:?}");
    }
}

// ---- golden frames: one per message; a change here is a change of the wire format ---------

fn golden_sensor_frames() -> [(SensorFrame, &'static str); 5] {
    let observation = Observation {
        t_us: 1_000_000,
        spot: SpotSummary {
            centroid: Pixel {
                u: 640.5,
                v: 512.25,
            },
            energy: 12345.0,
            peak: 200,
            saturated_px: 0,
            window_width: 16,
            window_height: 16,
        },
        tilt: Tilt {
            eta: 0.001,
            mu: -0.002,
        },
        flags: StatusFlags::CALIBRATED.union(StatusFlags::STREAMING),
    };
    let attitude = Attitude {
        t_us: 1_000_000,
        station_seq: 41,
        t_from_c: AttitudeQuaternion {
            w: 0.5,
            x: 0.5,
            y: 0.5,
            z: 0.5,
        },
        yaw: 0.25,
        pitch: -0.125,
        roll: 0.0625,
        wahba_loss: 1e-9,
        quality: AttitudeQuality {
            beam_residual: 1e-5,
            up_residual: 2e-5,
            beam_up_angle: 1.5,
        },
    };
    let status = Status {
        t_us: 5,
        code: StatusCode::CentroidNoSpot,
        flags: StatusFlags::empty(),
        reply_to: None,
    };
    let window = RawWindow::new(7, 100, 200, 2, 3, &[0, 1, 2, 253, 254, 255]).unwrap();
    let blob = ByteBuf::new(&[0x54, 0x53, 0x43, 0x42, 0x00]).unwrap();
    [
        (
            Frame {
                seq: 1,
                msg: SensorMessage::Observation(observation),
            },
            "00020104c0843d0101010104048440010101010402804001010107801cc840c801181010fca9f1d24d62503ffca9f1d24d6260bf03e85f128d00",
        ),
        (
            Frame {
                seq: 2,
                msg: SensorMessage::Attitude(attitude),
            },
            "00070201c0843d29010101010103e03f010101010103e03f010101010103e03f010101010103e03f010101010103d03f010101010103c0bf01010101011bb03f95d626e80b2e113ef168e388b5f8e43ef168e388b5f8f43e010101010107f83f39551b8600",
        ),
        (
            Frame {
                seq: 3,
                msg: SensorMessage::Status(status),
            },
            "000603020581020105a8eecd7f00",
        ),
        (
            Frame {
                seq: 4,
                msg: SensorMessage::RawWindow(window),
            },
            "000a04030764c8010203060a0102fdfeff228ca0cd00",
        ),
        (
            Frame {
                seq: 5,
                msg: SensorMessage::Calibration(blob),
            },
            "00080504055453434205f4b3f82d00",
        ),
    ]
}

fn golden_host_frames() -> [(HostFrame, &'static str); 3] {
    let reading = StationReading {
        t_us: 123_456_789,
        angles: StationAngles { hz: 1.25, v: 1.5 },
    };
    let blob = ByteBuf::new(&[0xAA; 3]).unwrap();
    [
        (
            Frame {
                seq: 40,
                msg: HostMessage::StationReading(reading),
            },
            "00022805959aef3a010101010103f43f010101010107f83f145d23fb00",
        ),
        (
            Frame {
                seq: 41,
                msg: HostMessage::CalibrationUpload(blob),
            },
            "000b290103aaaaaa20b5b00800",
        ),
        (
            Frame {
                seq: 42,
                msg: HostMessage::Command(Command::StartStreaming),
            },
            "00082a02013048aa8f00",
        ),
    ]
}

#[test]
fn golden_sensor_frames_are_stable() {
    for (frame, golden) in golden_sensor_frames() {
        let bytes = encoded(&frame);
        assert_eq!(hex(&bytes), golden, "{frame:?}");
        assert_eq!(decode_all::<SensorMessage>(&bytes).0, [Ok(frame)]);
    }
}

#[test]
fn golden_host_frames_are_stable() {
    for (frame, golden) in golden_host_frames() {
        let bytes = encoded(&frame);
        assert_eq!(hex(&bytes), golden, "{frame:?}");
        assert_eq!(decode_all::<HostMessage>(&bytes).0, [Ok(frame)]);
    }
}

// ---- messages from the core's results -------------------------------------------------------

#[test]
fn attitude_from_a_pipeline_result() {
    use crate::pipeline::{AttitudeQuality as PipelineQuality, AttitudeResult};
    use crate::station::beam_in_t;
    use crate::table::TableAngles;

    let t_from_c = *Rotation3::new(Vector3::new(0.1, -0.2, 0.3)).matrix();
    let station = StationAngles { hz: 0.5, v: 1.2 };
    let beam_in_t = beam_in_t(station);
    // The measured beam, 1e-4 rad off the station's beam about an axis perpendicular to it.
    let off_axis = Unit::new_normalize(beam_in_t.cross(&Vector3::z()));
    let measured_in_t = Rotation3::from_axis_angle(&off_axis, 1e-4) * beam_in_t;
    let yaw_pitch_roll = TableAngles {
        alpha: 0.25,
        beta: -0.125,
        gamma: 0.0625,
    };
    let result = AttitudeResult {
        t_from_c,
        yaw_pitch_roll,
        quality: PipelineQuality {
            pixel: Pixel { u: 600.0, v: 500.0 },
            spot: None,
            beam_in_c: t_from_c.transpose() * measured_in_t,
            up_in_c: t_from_c.transpose() * Vector3::z(),
            wahba_loss: 3e-9,
            beam_to_up_rad: 1.1,
        },
    };
    let attitude = Attitude::from_result(99, 41, station, &result);
    assert_eq!(attitude.t_us, 99);
    assert_eq!(attitude.station_seq, 41);
    assert_eq!(
        attitude.t_from_c,
        AttitudeQuaternion::from_rotation(&t_from_c)
    );
    // Copied bit for bit.
    let copied = [
        attitude.yaw,
        attitude.pitch,
        attitude.roll,
        attitude.wahba_loss,
        attitude.quality.beam_up_angle,
    ];
    assert_eq!(
        copied.map(f64::to_bits),
        [0.25, -0.125, 0.0625, 3e-9, 1.1].map(f64::to_bits)
    );
    assert!(
        (attitude.quality.beam_residual - 1e-4).abs() < 1e-15,
        "{attitude:?}"
    );
    assert!(attitude.quality.up_residual < 1e-15, "{attitude:?}");
}

#[test]
fn spot_summary_from_a_quality_record() {
    use crate::centroid::{SpotQuality, WindowRect};
    let quality = SpotQuality {
        energy_adu: 5000.0,
        peak_adu: 4000,
        saturated_pixels: 70_000,
        pixels_above_threshold: 40,
        window: WindowRect {
            col: 100,
            row: 200,
            width: 17,
            height: 19,
        },
        background_adu: 12.0,
        noise_adu: 1.5,
        threshold_adu: 20.0,
    };
    let centroid = Pixel {
        u: 108.25,
        v: 209.5,
    };
    assert_eq!(
        SpotSummary::from_quality(centroid, &quality),
        SpotSummary {
            centroid,
            energy: 5000.0,
            peak: 4000,
            // Beyond u16: sent as the largest value.
            saturated_px: u16::MAX,
            window_width: 17,
            window_height: 19,
        }
    );
}
