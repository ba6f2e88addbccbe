//! Head models and registration.

pub mod register;
