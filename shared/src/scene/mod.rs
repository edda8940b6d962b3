//! Scene files (TOML).
