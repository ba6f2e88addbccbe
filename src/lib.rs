//! headcraft pipeline.
