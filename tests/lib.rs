//! End-to-end tests, linked as one binary (see `suite/`).
mod suite;
