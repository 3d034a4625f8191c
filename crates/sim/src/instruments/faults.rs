//! Switchable faults of a virtual instrument, shared between the test (or `tscal acquire
//! --simulated`) and the device thread. Each counter-style fault applies to that many next
//! replies and then clears itself.

use std::sync::atomic::{AtomicBool, AtomicU32, AtomicU64, Ordering};
use std::time::Duration;

/// Bytes sent before a reply by [`Faults::garbage_before`]: control characters and letters,
/// none of which starts a frame in any of the protocols here (no `%`, `@`, `0x77`, `0x00`,
/// LF).
pub const GARBAGE: &[u8] = &[0xFF, 0x13, 0x07, b'x', 0x1B, b'#', 0xFE];

/// The fault switches of one instrument. All off by default.
#[derive(Debug, Default)]
pub struct Faults {
    reply_delay_us: AtomicU64,
    drop_next: AtomicU32,
    garbage_next: AtomicU32,
    corrupt_next: AtomicU32,
    lock_lost: AtomicBool,
    vanish_after: AtomicU32,
    vanish_armed: AtomicBool,
    vanished: AtomicBool,
}

impl Faults {
    /// Delays every reply by `delay` (zero switches it off): a slow or busy instrument.
    pub fn set_reply_delay(&self, delay: Duration) {
        self.reply_delay_us.store(
            u64::try_from(delay.as_micros()).unwrap_or(u64::MAX),
            Ordering::Relaxed,
        );
    }

    /// Swallows the next `count` replies: a lost frame, a request the instrument never saw.
    pub fn drop_replies(&self, count: u32) {
        self.drop_next.store(count, Ordering::Relaxed);
    }

    /// Sends [`GARBAGE`] before each of the next `count` replies: line noise, a glitch.
    pub fn garbage_before(&self, count: u32) {
        self.garbage_next.store(count, Ordering::Relaxed);
    }

    /// Flips one bit in the middle of each of the next `count` replies, so its checksum (where
    /// the protocol has one) no longer matches: a bit error on the cable.
    pub fn corrupt_replies(&self, count: u32) {
        self.corrupt_next.store(count, Ordering::Relaxed);
    }

    /// Makes a total station lose its lock on the prism (it stays lost until re-locked with
    /// fine adjust and lock-in). Other instruments ignore it.
    pub fn lose_lock(&self) {
        self.lock_lost.store(true, Ordering::Relaxed);
    }

    /// Lets the device send `replies` more replies, then close its port for good: a cable
    /// pulled or a device switched off mid-run.
    pub fn vanish_after(&self, replies: u32) {
        self.vanish_after.store(replies, Ordering::Relaxed);
        self.vanish_armed.store(true, Ordering::Relaxed);
        if replies == 0 {
            self.vanished.store(true, Ordering::Relaxed);
        }
    }

    /// True once the device has vanished.
    pub fn has_vanished(&self) -> bool {
        self.vanished.load(Ordering::Relaxed)
    }

    /// Takes the lost-lock event (true once per [`Faults::lose_lock`]).
    pub fn take_lock_lost(&self) -> bool {
        self.lock_lost.swap(false, Ordering::Relaxed)
    }

    /// Passes one outgoing message through the faults: `None` if it is dropped (or the device
    /// has vanished), otherwise the bytes to send, after any delay.
    pub fn apply(&self, mut message: Vec<u8>) -> Option<Vec<u8>> {
        if self.has_vanished() {
            return None;
        }
        let delay = Duration::from_micros(self.reply_delay_us.load(Ordering::Relaxed));
        if !delay.is_zero() {
            std::thread::sleep(delay);
        }
        if take_one(&self.drop_next) {
            return None;
        }
        if take_one(&self.corrupt_next) && !message.is_empty() {
            let middle = message.len() / 2;
            message[middle] ^= 0x01;
        }
        if take_one(&self.garbage_next) {
            let mut noisy = GARBAGE.to_vec();
            noisy.extend(message);
            message = noisy;
        }
        if self.vanish_armed.load(Ordering::Relaxed) && !take_one(&self.vanish_after) {
            self.vanished.store(true, Ordering::Relaxed);
            return None;
        }
        Some(message)
    }
}

/// Decrements a counter that is above zero; true if it was.
fn take_one(counter: &AtomicU32) -> bool {
    counter
        .fetch_update(Ordering::Relaxed, Ordering::Relaxed, |n| n.checked_sub(1))
        .is_ok()
}
