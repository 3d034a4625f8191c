//! A bounded byte string that lives in a fixed array, for the blob and window payloads.

use core::fmt;

use serde::de::{Error as _, SeqAccess, Visitor};
use serde::{Deserialize, Deserializer, Serialize, Serializer};

/// Up to `N` bytes stored inline, serialized as a byte string (postcard: varint length, then the
/// bytes). Deserializing more than `N` bytes is an error, never a truncation.
#[derive(Clone, Copy)]
pub struct ByteBuf<const N: usize> {
    len: usize,
    data: [u8; N],
}

impl<const N: usize> ByteBuf<N> {
    /// The capacity in bytes.
    pub const CAPACITY: usize = N;

    /// Copies `bytes`; `None` when they are longer than `N`.
    pub fn new(bytes: &[u8]) -> Option<Self> {
        let mut data = [0u8; N];
        data.get_mut(..bytes.len())?.copy_from_slice(bytes);
        Some(Self {
            len: bytes.len(),
            data,
        })
    }

    /// The stored bytes.
    pub fn as_slice(&self) -> &[u8] {
        // `len <= N` is kept by every constructor.
        &self.data[..self.len]
    }
}

impl<const N: usize> From<[u8; N]> for ByteBuf<N> {
    fn from(data: [u8; N]) -> Self {
        Self { len: N, data }
    }
}

impl<const N: usize> PartialEq for ByteBuf<N> {
    fn eq(&self, other: &Self) -> bool {
        self.as_slice() == other.as_slice()
    }
}

impl<const N: usize> Eq for ByteBuf<N> {}

impl<const N: usize> fmt::Debug for ByteBuf<N> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "ByteBuf<{N}>({:02x?})", self.as_slice())
    }
}

impl<const N: usize> Serialize for ByteBuf<N> {
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        serializer.serialize_bytes(self.as_slice())
    }
}

impl<'de, const N: usize> Deserialize<'de> for ByteBuf<N> {
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        deserializer.deserialize_bytes(ByteBufVisitor::<N>)
    }
}

struct ByteBufVisitor<const N: usize>;

impl<'de, const N: usize> Visitor<'de> for ByteBufVisitor<N> {
    type Value = ByteBuf<N>;

    fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "at most {N} bytes")
    }

    fn visit_bytes<E: serde::de::Error>(self, bytes: &[u8]) -> Result<ByteBuf<N>, E> {
        ByteBuf::new(bytes).ok_or_else(|| E::invalid_length(bytes.len(), &self))
    }

    /// Formats without a byte-string type (JSON) hand the bytes over as a sequence.
    fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<ByteBuf<N>, A::Error> {
        let mut buf = ByteBuf {
            len: 0,
            data: [0u8; N],
        };
        while let Some(byte) = seq.next_element::<u8>()? {
            let slot = buf
                .data
                .get_mut(buf.len)
                .ok_or_else(|| A::Error::invalid_length(N + 1, &self))?;
            *slot = byte;
            buf.len += 1;
        }
        Ok(buf)
    }
}
