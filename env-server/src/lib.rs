//! tensiongym's shared-memory server: [`protocol`] (the wire types,
//! mirrored by the Python client), [`server`] (the serving loop) and
//! [`client`] (a Rust client, for the tests and the latency benchmark).

pub mod client;
pub mod protocol;
pub mod server;
