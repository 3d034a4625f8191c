//! Leica GeoCOM ASCII for the TPS1200 / TS15 / TS16 / MS60 total stations: the [`codec`]
//! (pure functions over `&str`), the [`rpc`] types, the [`return_code`] table and the
//! [`client`] over a transport, with the two-face reduction in [`faces`].

pub mod client;
pub mod codec;
pub mod faces;
pub mod return_code;
pub mod rpc;

pub use client::{GeoComClient, GeoComConfig, GeoComError, GeoComFailure, GeoComStats, Reply};
pub use faces::{FaceReading, TwoFace};
pub use return_code::{Class, ReturnCode};
