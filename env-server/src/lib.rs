//! tensiongym's shared-memory server: [`protocol`] (the wire types,
//! mirrored by the Python client) and [`server`] (the serving loop).

pub mod protocol;
pub mod server;
