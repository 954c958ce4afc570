//! Writes the ROS 2 package `flatflow_msgs` generated from `schemas/*.msg`: to the directory
//! given as the only argument, else to the repository's `ros2/flatflow_msgs`.

use std::path::{Path, PathBuf};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let out = match std::env::args_os().nth(1) {
        Some(dir) => PathBuf::from(dir),
        None => repository().join("ros2/flatflow_msgs"),
    };
    for path in flatflow_ros2::generate_package(&out)? {
        println!("wrote {}", path.display());
    }
    Ok(())
}

/// The repository's root: two levels above this crate.
fn repository() -> PathBuf {
    let manifest = Path::new(env!("CARGO_MANIFEST_DIR"));
    manifest.ancestors().nth(2).unwrap_or(manifest).to_owned()
}
