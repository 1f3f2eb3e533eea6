//! RPL on a robot: bindings from a program's sensors, events and externs
//! to ROS 2 topics and services over zenoh (as rmw_zenoh lays them out) or
//! to plain zenoh key expressions, and robot logs (MCAP) in and out.
//!
//! The pieces, each in its own file:
//! - [`iface`]: ROS 2 interfaces from their `.msg`/`.srv`/`.action` files;
//! - [`rihs`]: their type hashes (REP 2011);
//! - [`plan`]: how a binding's values sit in a message;
//! - [`cdr`]: the wire format;
//! - [`binding`]: the binding file, checked against the program;
//! - [`keys`]: rmw_zenoh's key expressions and liveliness tokens;
//! - [`live`]: the zenoh session that feeds a running VM;
//! - [`bag`]: MCAP logs read into a run and traces written out.
#![forbid(unsafe_code)]

pub mod bag;
pub mod binding;
pub mod cdr;
pub mod codec;
pub mod iface;
pub mod keys;
pub mod live;
pub mod plan;
pub mod qos;
pub mod rihs;
