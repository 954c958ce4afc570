//! Minimum-snap QP (stub).
