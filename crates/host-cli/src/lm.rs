//! A Levenberg–Marquardt least-squares solver on faer, shared by every estimation in tscal.
