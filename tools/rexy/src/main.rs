//! `rexy`: the command line of the rexy block-diagram runtime, with the built-in blocks. The
//! command line itself is the `rexy` library ([`rexy::main_with`]), so that a user's own
//! binary can have it too, with their blocks compiled in.

use std::process::ExitCode;

fn main() -> ExitCode {
    rexy::main_with(|_| {})
}
