//! The frame decoders allocate no more than the file can fill: a header claiming the largest
//! frame (16 384 × 16 384 px, 512 MiB of pixels) on a file of a few dozen bytes is refused before
//! any buffer of that size is made.

use std::cell::Cell;

use tscal_dataset::frame::GreyFrame;

#[path = "../../../fuzz/allocation_hook.rs"]
mod allocation_hook;

thread_local! {
    /// The largest single allocation of this thread since the last [`largest_allocation`].
    static LARGEST: Cell<usize> = const { Cell::new(0) };
}

/// Records the request on this thread's slot; a const-initialised `Cell` never allocates.
fn record(size: usize) {
    // `try_with`: the slot is gone while the thread is being torn down.
    let _ = LARGEST.try_with(|largest| largest.set(largest.get().max(size)));
}

#[global_allocator]
static ALLOCATOR: allocation_hook::Hooked = allocation_hook::Hooked(record);

/// The largest single allocation `f` makes on this thread.
fn largest_allocation(f: impl FnOnce()) -> usize {
    LARGEST.with(|largest| largest.set(0));
    f();
    LARGEST.with(Cell::get)
}

const ONE_MIB: usize = 1 << 20;

#[test]
fn a_pgm_header_claiming_a_huge_frame_allocates_nothing_large() {
    let pgm = b"P5\n16384 16384\n4095\n\x00\x01".to_vec();
    let largest = largest_allocation(|| assert!(GreyFrame::decode_pgm(&pgm, 12).is_err()));
    assert!(largest < ONE_MIB, "largest allocation {largest} bytes");
}

#[test]
fn a_png_header_claiming_a_huge_frame_allocates_nothing_large() {
    // A 1 × 1 frame's PNG with its width and height changed to 16 384 (and the IHDR CRC fixed):
    // a valid header over a few bytes of image data.
    let mut png = GreyFrame::new(1, 1, 12)
        .expect("valid shape")
        .encode_png()
        .expect("encodes");
    let ihdr = png
        .windows(4)
        .position(|w| w == b"IHDR")
        .expect("PNG has an IHDR");
    png[ihdr + 4..ihdr + 12].copy_from_slice(&[0, 0, 0x40, 0, 0, 0, 0x40, 0]);
    let crc = crc32(&png[ihdr..ihdr + 17]);
    png[ihdr + 17..ihdr + 21].copy_from_slice(&crc.to_be_bytes());
    let largest = largest_allocation(|| assert!(GreyFrame::decode_png(&png, 12).is_err()));
    assert!(largest < ONE_MIB, "largest allocation {largest} bytes");
}

/// CRC-32/ISO-HDLC, bit by bit (PNG's chunk CRC), declared here so the test does not trust the
/// encoder.
fn crc32(bytes: &[u8]) -> u32 {
    let mut crc = u32::MAX;
    for &byte in bytes {
        crc ^= u32::from(byte);
        for _ in 0..8 {
            crc = if crc & 1 == 1 {
                (crc >> 1) ^ 0xEDB8_8320
            } else {
                crc >> 1
            };
        }
    }
    !crc
}
