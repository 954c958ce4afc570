//! The ROS 2 package committed at `ros2/flatflow_msgs` is what `schemas/*.msg` generate.

use flatflow_ros2::package::{self, embedded_msg_files, read_msg_dir, REGENERATE};
use std::path::{Path, PathBuf};

/// The repository's root: two levels above this crate.
fn repo() -> PathBuf {
    let manifest = Path::new(env!("CARGO_MANIFEST_DIR"));
    manifest
        .ancestors()
        .nth(2)
        .expect("crates/ros2 is two levels deep")
        .to_owned()
}

#[test]
fn the_committed_package_is_in_sync_with_the_schemas() {
    let dir = repo().join("ros2/flatflow_msgs");
    let differences =
        package::check_package(&dir).expect("the package generates and the directory reads");
    let listed: Vec<String> = differences.iter().map(ToString::to_string).collect();
    assert!(
        differences.is_empty(),
        "ros2/flatflow_msgs is not what schemas/*.msg generate:\n  {}\nrewrite it with `{REGENERATE}`",
        listed.join("\n  ")
    );
}

#[test]
fn the_package_is_made_of_every_schema() {
    // flatflow-msgs embeds the schemas its types use; a schema no type uses would be left out.
    let on_disk = read_msg_dir(&repo().join("schemas")).expect("schemas/ reads");
    let embedded = embedded_msg_files().expect("the embedded schemas split");
    let names =
        |files: &[package::MsgFile]| files.iter().map(|f| f.name.clone()).collect::<Vec<_>>();
    assert_eq!(names(&embedded), names(&on_disk));
    assert_eq!(embedded, on_disk, "the embedded text is the files' text");
}
