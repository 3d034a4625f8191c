//! Calibration and verification of the total-station attitude sensor ([G] §3–4).
