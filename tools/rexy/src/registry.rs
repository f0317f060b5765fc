//! The registry of every block type a `rexy` binary knows, assembled in one place: the
//! built-in crates, then the user's own (through [`crate::main_with`]).

use rexy_runtime::Registry;

/// All block types: `rexy-std`, then `rexy-robot`, then what `user` registers.
pub fn assemble(user: impl FnOnce(&mut Registry)) -> Registry {
    let mut r = Registry::new();
    rexy_std::register(&mut r);
    rexy_robot::register(&mut r);
    user(&mut r);
    r
}
