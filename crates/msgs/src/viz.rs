//! Viz types (stub).
