//! rexy-std (to be written).
