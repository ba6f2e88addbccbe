//! Central-difference gradient checker (f64) used by every crate's property tests.
