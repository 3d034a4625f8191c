extern crate std;

use std::vec::Vec;

use nalgebra::{Matrix3, Rotation3, Vector3};
use proptest::prelude::*;

use super::*;

#[path = "../../tests/support/intrinsics.rs"]
mod support;
use support::intrinsics;

/// CRC-32/ISO-HDLC, declared here again so the tests do not trust the module's constant.
const TEST_CRC: Crc<u32> = Crc::<u32>::new(&crc::CRC_32_ISO_HDLC);

fn nominal_c_from_i() -> Matrix3<f64> {
    // Table 1's ideal c_from_i (DESIGN.md §2): z_c along x_i.
    Matrix3::new(0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 1.0, 0.0, 0.0)
}

fn fixture() -> SensorCalibration {
    SensorCalibration::new(
        4711,
        Intrinsics {
            ax: 2264.0,
            ay: 2263.5,
            u0: 640.25,
            v0: 512.75,
            k1: -0.125,
            k2: 0.0625,
        },
        nominal_c_from_i(),
        ObservationSigmas {
            beam: 7.0e-5,
            up: 4.4e-5,
        },
        15.0_f64.to_radians(),
    )
    .expect("the fixture is a valid record")
}

/// The fixture's blob, frozen: a change here is a change of the flash format.
const GOLDEN_BLOB_HEX: &str = concat!(
    "545343420100a00067120000", // magic, version 1, length 160, sensor id 4711
    "0000000000b0a140",         // ax
    "0000000000afa140",         // ay
    "0000000000028440",         // u0
    "0000000000068040",         // v0
    "000000000000c0bf",         // k1
    "000000000000b03f",         // k2
    "0000000000000000",         // c_from_i
    "000000000000f03f",         // c_from_i
    "0000000000000000",         // c_from_i
    "0000000000000000",         // c_from_i
    "0000000000000000",         // c_from_i
    "000000000000f03f",         // c_from_i
    "000000000000f03f",         // c_from_i
    "0000000000000000",         // c_from_i
    "0000000000000000",         // c_from_i
    "d2fbc6d79e59123f",         // sigma_beam
    "a226fa7c9411073f",         // sigma_up
    "65732d3852c1d03f",         // inclinometer_range
    "9407045c",                 // CRC-32
);

fn hex(bytes: &[u8]) -> std::string::String {
    bytes.iter().map(|b| std::format!("{b:02x}")).collect()
}

/// Rewrites the CRC of a blob whose fields a test has edited.
fn recrc(mut blob: [u8; BLOB_LEN]) -> [u8; BLOB_LEN] {
    let crc = TEST_CRC.checksum(&blob[..156]);
    blob[156..].copy_from_slice(&crc.to_le_bytes());
    blob
}

fn with_f64(blob: [u8; BLOB_LEN], at: usize, value: f64) -> [u8; BLOB_LEN] {
    let mut edited = blob;
    edited[at..at + 8].copy_from_slice(&value.to_le_bytes());
    recrc(edited)
}

#[test]
fn crc_is_crc32_iso_hdlc() {
    assert_eq!(BLOB_CRC.checksum(b"123456789"), 0xCBF4_3926);
}

#[test]
fn blob_layout_matches_the_documented_table() {
    let cal = fixture();
    let mut expected = Vec::new();
    expected.extend_from_slice(b"TSCB");
    expected.extend_from_slice(&1u16.to_le_bytes());
    expected.extend_from_slice(&160u16.to_le_bytes());
    expected.extend_from_slice(&4711u32.to_le_bytes());
    let m = nominal_c_from_i();
    let floats = [
        2264.0,
        2263.5,
        640.25,
        512.75,
        -0.125,
        0.0625, // intrinsics
        m[(0, 0)],
        m[(0, 1)],
        m[(0, 2)],
        m[(1, 0)],
        m[(1, 1)],
        m[(1, 2)],
        m[(2, 0)],
        m[(2, 1)],
        m[(2, 2)], // row-major
        7.0e-5,
        4.4e-5,
        15.0_f64.to_radians(),
    ];
    for value in floats {
        expected.extend_from_slice(&value.to_le_bytes());
    }
    assert_eq!(expected.len(), 156);
    let crc = TEST_CRC.checksum(&expected);
    expected.extend_from_slice(&crc.to_le_bytes());
    assert_eq!(cal.encode().as_slice(), expected.as_slice());
}

#[test]
fn golden_blob() {
    assert_eq!(hex(&fixture().encode()), GOLDEN_BLOB_HEX);
}

#[test]
fn decode_accepts_the_golden_blob() {
    let blob: Vec<u8> = (0..GOLDEN_BLOB_HEX.len() / 2)
        .map(|i| u8::from_str_radix(&GOLDEN_BLOB_HEX[2 * i..2 * i + 2], 16).unwrap())
        .collect();
    assert_eq!(SensorCalibration::decode(&blob), Ok(fixture()));
}

#[test]
fn rejects_wrong_slice_lengths() {
    let blob = fixture().encode();
    for len in [0, 7, 8, 100, 159] {
        assert_eq!(
            SensorCalibration::decode(&blob[..len]),
            Err(BlobError::Length { found: len })
        );
    }
    let mut longer = blob.to_vec();
    longer.push(0);
    assert_eq!(
        SensorCalibration::decode(&longer),
        Err(BlobError::Length { found: 161 })
    );
}

#[test]
fn rejects_erased_flash_as_bad_magic() {
    let erased = [0xFF; BLOB_LEN];
    assert_eq!(
        SensorCalibration::decode(&erased),
        Err(BlobError::BadMagic { found: [0xFF; 4] })
    );
}

#[test]
fn rejects_another_version_before_its_length() {
    let mut blob = fixture().encode();
    blob[4..6].copy_from_slice(&2u16.to_le_bytes());
    // A version-2 blob of another size is still reported as a version mismatch.
    assert_eq!(
        SensorCalibration::decode(&recrc(blob)[..100]),
        Err(BlobError::UnsupportedVersion { found: 2 })
    );
}

#[test]
fn rejects_a_wrong_length_field() {
    let mut blob = fixture().encode();
    blob[6..8].copy_from_slice(&161u16.to_le_bytes());
    assert_eq!(
        SensorCalibration::decode(&recrc(blob)),
        Err(BlobError::LengthField { found: 161 })
    );
}

#[test]
fn rejects_a_bad_crc() {
    let mut blob = fixture().encode();
    let stored = u32::from_le_bytes([blob[156], blob[157], blob[158], blob[159]]);
    blob[20] ^= 0x01;
    let computed = TEST_CRC.checksum(&blob[..156]);
    assert_eq!(
        SensorCalibration::decode(&blob),
        Err(BlobError::BadCrc { stored, computed })
    );
}

#[test]
fn rejects_non_finite_fields_by_name() {
    let blob = fixture().encode();
    let cases = [
        (12, "intrinsics.ax"),
        (52, "intrinsics.k2"),
        (60 + 8 * 4, "c_from_i"),
        (132, "sigmas.beam"),
        (140, "sigmas.up"),
        (148, "inclinometer_range"),
    ];
    for (at, field) in cases {
        for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            assert_eq!(
                SensorCalibration::decode(&with_f64(blob, at, bad)),
                Err(BlobError::InvalidRecord(CalibrationError::NonFinite {
                    field
                })),
                "{field} = {bad}"
            );
        }
    }
}

#[test]
fn rejects_a_non_orthonormal_matrix() {
    // m01 = 1 + 1e-6: a scaled column.
    let blob = with_f64(fixture().encode(), 60 + 8, 1.0 + 1e-6);
    match SensorCalibration::decode(&blob) {
        Err(BlobError::InvalidRecord(CalibrationError::NotOrthonormal { max_deviation })) => {
            assert!((max_deviation - 2e-6).abs() < 1e-9, "{max_deviation}");
        }
        other => panic!("{other:?}"),
    }
}

#[test]
fn rejects_a_reflection() {
    // Negating m20 turns the cyclic permutation into a reflection.
    let blob = with_f64(fixture().encode(), 60 + 8 * 6, -1.0);
    assert_eq!(
        SensorCalibration::decode(&blob),
        Err(BlobError::InvalidRecord(
            CalibrationError::ImproperRotation { determinant: -1.0 }
        ))
    );
}

#[test]
fn rejects_out_of_range_fields() {
    let blob = fixture().encode();
    let cases = [
        (12, "intrinsics.ax", -2264.0),
        (20, "intrinsics.ay", 0.0),
        (132, "sigmas.beam", 0.0),
        (140, "sigmas.up", -1e-5),
        (148, "inclinometer_range", 0.0),
        (148, "inclinometer_range", core::f64::consts::FRAC_PI_2),
    ];
    for (at, field, value) in cases {
        assert_eq!(
            SensorCalibration::decode(&with_f64(blob, at, value)),
            Err(BlobError::InvalidRecord(CalibrationError::OutOfRange {
                field,
                value
            })),
            "{field} = {value}"
        );
    }
}

#[test]
fn wahba_weights_are_inverse_variances_normalised() {
    let cal = SensorCalibration::new(
        1,
        *fixture().intrinsics(),
        nominal_c_from_i(),
        ObservationSigmas {
            beam: 1e-4,
            up: 2e-4,
        },
        0.2,
    )
    .unwrap();
    let weights = cal.wahba_weights();
    // 1/σ² = 1e8 and 2.5e7: p = 0.8, 0.2.
    assert!((weights.beam - 0.8).abs() < 1e-15, "{weights:?}");
    assert!((weights.up - 0.2).abs() < 1e-15, "{weights:?}");
}

fn calibration_strategy() -> impl Strategy<Value = SensorCalibration> {
    (
        any::<u32>(),
        intrinsics(),
        prop::array::uniform3(-3.0..3.0f64),
        1e-7..1e-2f64,
        1e-7..1e-2f64,
        1e-3..1.5f64,
    )
        .prop_map(|(id, intrinsics, rotation_vector, beam, up, range)| {
            let c_from_i = *Rotation3::new(Vector3::from(rotation_vector)).matrix();
            SensorCalibration::new(
                id,
                intrinsics,
                c_from_i,
                ObservationSigmas { beam, up },
                range,
            )
            .expect("a rotation from a rotation vector is orthonormal to rounding")
        })
}

proptest! {
    #[test]
    fn encode_decode_round_trip(cal in calibration_strategy()) {
        prop_assert_eq!(SensorCalibration::decode(&cal.encode()), Ok(cal));
    }

    #[test]
    fn any_flipped_bit_is_rejected(cal in calibration_strategy(), bit in 0..BLOB_LEN * 8) {
        let mut blob = cal.encode();
        blob[bit / 8] ^= 1 << (bit % 8);
        prop_assert!(SensorCalibration::decode(&blob).is_err());
    }

    #[test]
    fn decode_never_panics_on_random_bytes(bytes in prop::collection::vec(any::<u8>(), 0..200)) {
        let _ = SensorCalibration::decode(&bytes);
    }

    #[test]
    fn decode_never_panics_on_random_fields_with_a_good_header(
        fields in prop::collection::vec(any::<u8>(), 148)
    ) {
        let mut blob = fixture().encode();
        blob[8..156].copy_from_slice(&fields);
        // Whatever the fields hold, the result is a checked record or a typed error.
        if let Ok(cal) = SensorCalibration::decode(&recrc(blob)) {
            prop_assert_eq!(cal.encode(), recrc(blob));
        }
    }
}

#[cfg(feature = "serde")]
mod serde_feature {
    use super::*;

    #[test]
    fn serde_round_trip() {
        let cal = fixture();
        let bytes = postcard::to_allocvec(&cal).unwrap();
        assert_eq!(
            postcard::from_bytes::<SensorCalibration>(&bytes).unwrap(),
            cal
        );
    }

    #[test]
    fn serde_refuses_an_invalid_record() {
        let cal = fixture();
        let mut bytes = postcard::to_allocvec(&cal).unwrap();
        // The last 8 bytes are `inclinometer_range`.
        let at = bytes.len() - 8;
        bytes[at..].copy_from_slice(&f64::NAN.to_le_bytes());
        assert!(postcard::from_bytes::<SensorCalibration>(&bytes).is_err());
    }
}
