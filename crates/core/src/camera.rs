//! The pinhole camera with two-term radial distortion ([G] Eqs. 1–3) and its exact inversion.

/// The six intrinsic parameters of [G] Eq. 1–3.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Intrinsics {
    /// Scale factor along u: focal length over pixel pitch, in px.
    pub ax: f64,
    /// Scale factor along v, in px.
    pub ay: f64,
    /// Principal point u coordinate, in px.
    pub u0: f64,
    /// Principal point v coordinate, in px.
    pub v0: f64,
    /// First radial distortion coefficient (dimensionless).
    pub k1: f64,
    /// Second radial distortion coefficient (dimensionless).
    pub k2: f64,
}

/// A (distorted, as measured) image position in pixels.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Pixel {
    /// Column coordinate, px.
    pub u: f64,
    /// Row coordinate, px.
    pub v: f64,
}
