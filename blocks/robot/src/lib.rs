//! rexy-robot (to be written).
