//! Physically faithful simulations of the calibration bench with known truth, and virtual
//! instruments that speak the drivers' protocols.
