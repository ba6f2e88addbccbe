//! Head models and registration.
