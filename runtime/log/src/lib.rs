//! rexy-log (to be written).
