//! ARCADE's local servers.
//!
//! A crate of its own because it is a responsibility none of the others has: network servers
//! that talk to a person's browser or headset, with their web assets embedded in the binary.
//! Both the CLI (`arcade-cli review`, `arcade-cli collect`) and the Python package use it, so the
//! servers live in a library, as the architecture asks of all shared logic.
//!
//! - [`review`]: the 3D review of candidates in the browser (the paper's step 3).
//! - [`collect`]: live AR collection, the robot side of the headset loop (the paper's step 1).
//! - [`http`]: what both servers share: loopback-only binding, embedded assets, request checks.

pub mod collect;
mod error;
pub mod http;
pub mod review;

pub use error::{Error, Result};
