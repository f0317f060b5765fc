//! The executive: runs a [`Plan`](crate::diagram::Plan) in real time ([`realtime`]) or in
//! simulated time ([`sim`]).
