//! Mesh files (placeholder)
