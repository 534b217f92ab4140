//! End-to-end tests, linked as one binary (see `suite/`).
#![allow(clippy::needless_range_loop)]
mod suite;
