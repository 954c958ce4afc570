//! The ROS 2 package `flatflow_msgs`: our `.msg` files with the package.xml and
//! CMakeLists.txt that `colcon build` turns into ROS 2 types.
//!
//! [`package_files`] makes the files from `.msg` sources (a pure function), [`write_package`]
//! writes them to a directory, [`diff_package`] names every difference between a directory
//! and them. [`generate_package`] and [`check_package`] do it for the schemas compiled into
//! `flatflow-msgs` (`schemas/*.msg`, [`embedded_msg_files`]).

use crate::hash::TypeDescription;
use crate::msg::{parse_definition, schema_sections, MessageSpec, Schema, TypeName};
use crate::{message_types, Ros2Error};
use std::collections::{BTreeMap, BTreeSet};
use std::fmt;
use std::fs;
use std::path::{Path, PathBuf};

/// The package's name, the package of our message types.
pub const PACKAGE: &str = "flatflow_msgs";

/// The command that rewrites the package committed at `ros2/flatflow_msgs`.
pub const REGENERATE: &str = "cargo run -p flatflow-ros2 --example ros2_package";

/// One `.msg` file: the message's name (the file's stem) and its text.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct MsgFile {
    /// The message's name, e.g. `Measurement`.
    pub name: String,
    /// The file's text.
    pub text: String,
}

/// A file of the generated package.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct GeneratedFile {
    /// Its path relative to the package's directory, e.g. `msg/Clock.msg`.
    pub path: PathBuf,
    /// Its contents.
    pub contents: String,
}

/// How a directory differs from the generated package.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Difference {
    /// A generated file is not in the directory.
    Missing(PathBuf),
    /// The directory's file has other contents.
    Changed(PathBuf),
    /// The directory has a file the package does not.
    Extra(PathBuf),
}

impl fmt::Display for Difference {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Missing(p) => write!(f, "missing: {}", p.display()),
            Self::Changed(p) => write!(f, "changed: {}", p.display()),
            Self::Extra(p) => write!(f, "not generated: {}", p.display()),
        }
    }
}

/// Writes the package generated from `schemas/*.msg` (as compiled into `flatflow-msgs`) to
/// `out` and returns the paths written; what a `flatflow ros2 package --out DIR` runs.
pub fn generate_package(out: &Path) -> Result<Vec<PathBuf>, Ros2Error> {
    let files = package_files(&embedded_msg_files()?)?;
    write_package(&files, out)
}

/// How `dir` differs from the package generated from `schemas/*.msg` (empty: in sync).
pub fn check_package(dir: &Path) -> Result<Vec<Difference>, Ros2Error> {
    let files = package_files(&embedded_msg_files()?)?;
    diff_package(&files, dir)
}

/// The `.msg` files of `flatflow_msgs` as `flatflow-msgs` embeds them (each type's schema
/// starts with its file, its dependencies follow), sorted by name.
pub fn embedded_msg_files() -> Result<Vec<MsgFile>, Ros2Error> {
    let mut files = BTreeMap::new();
    for (type_name, schema) in message_types() {
        let root = TypeName::parse(type_name)?;
        if root.package != PACKAGE {
            continue;
        }
        for (name, text) in schema_sections(&root, schema)? {
            if name.package != PACKAGE {
                continue;
            }
            if files
                .insert(name.name.clone(), text)
                .is_some_and(|old| old != text)
            {
                return Err(Ros2Error::DuplicateType(name.to_string()));
            }
        }
    }
    Ok(files
        .into_iter()
        .map(|(name, text)| MsgFile {
            name,
            text: text.to_owned(),
        })
        .collect())
}

/// The `*.msg` files of a directory (e.g. the repository's `schemas/`), sorted by name.
pub fn read_msg_dir(dir: &Path) -> Result<Vec<MsgFile>, Ros2Error> {
    let mut files = Vec::new();
    for entry in fs::read_dir(dir).map_err(io_error(dir))? {
        let path = entry.map_err(io_error(dir))?.path();
        let Some(name) = path.file_stem().and_then(|s| s.to_str()) else {
            continue;
        };
        if path.extension().is_some_and(|e| e == "msg") && path.is_file() {
            let text = fs::read_to_string(&path).map_err(io_error(&path))?;
            files.push(MsgFile {
                name: name.to_owned(),
                text,
            });
        }
    }
    files.sort_by(|a, b| a.name.cmp(&b.name));
    Ok(files)
}

/// The files of the package `flatflow_msgs` made of `msgs`: package.xml, CMakeLists.txt,
/// README.md and msg/*.msg. Fails if a message does not parse or refers to a message of the
/// package that is not among them.
pub fn package_files(msgs: &[MsgFile]) -> Result<Vec<GeneratedFile>, Ros2Error> {
    let specs = parse_package(msgs)?;
    let deps = dependencies(specs.values());
    let mut files = vec![
        file("package.xml", package_xml(&deps)),
        file("CMakeLists.txt", cmake_lists(msgs, &deps)),
        file("README.md", readme(&specs)),
    ];
    for m in msgs {
        files.push(file(&format!("msg/{}.msg", m.name), m.text.clone()));
    }
    Ok(files)
}

/// Writes `files` under `dir` (creating it) and removes the `msg/*.msg` files they do not
/// include, so that a message dropped from the sources leaves the package too.
pub fn write_package(files: &[GeneratedFile], dir: &Path) -> Result<Vec<PathBuf>, Ros2Error> {
    let mut written = Vec::new();
    for f in files {
        let path = dir.join(&f.path);
        if let Some(parent) = path.parent() {
            fs::create_dir_all(parent).map_err(io_error(parent))?;
        }
        fs::write(&path, &f.contents).map_err(io_error(&path))?;
        written.push(path);
    }
    let msg_dir = dir.join("msg");
    let generated: BTreeSet<&Path> = files.iter().map(|f| f.path.as_path()).collect();
    for stale in list_files(&msg_dir)?
        .into_iter()
        .map(|p| Path::new("msg").join(p))
    {
        if stale.extension().is_some_and(|e| e == "msg") && !generated.contains(stale.as_path()) {
            let path = dir.join(&stale);
            fs::remove_file(&path).map_err(io_error(&path))?;
        }
    }
    Ok(written)
}

/// Every difference between `dir` and `files`, in path order.
pub fn diff_package(files: &[GeneratedFile], dir: &Path) -> Result<Vec<Difference>, Ros2Error> {
    let mut differences = Vec::new();
    for f in files {
        let path = dir.join(&f.path);
        match fs::read(&path) {
            Ok(bytes) if bytes == f.contents.as_bytes() => {}
            Ok(_) => differences.push(Difference::Changed(f.path.clone())),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
                differences.push(Difference::Missing(f.path.clone()))
            }
            Err(source) => return Err(Ros2Error::Io { path, source }),
        }
    }
    let generated: BTreeSet<&Path> = files.iter().map(|f| f.path.as_path()).collect();
    let extra = list_files(dir)?
        .into_iter()
        .filter(|p| !generated.contains(p.as_path()));
    differences.extend(extra.map(Difference::Extra));
    differences.sort_by(|a, b| path_of(a).cmp(path_of(b)));
    Ok(differences)
}

/// Turns an I/O error on `path` into a [`Ros2Error`].
fn io_error(path: &Path) -> impl FnOnce(std::io::Error) -> Ros2Error + '_ {
    move |source| Ros2Error::Io {
        path: path.to_owned(),
        source,
    }
}

fn path_of(d: &Difference) -> &Path {
    match d {
        Difference::Missing(p) | Difference::Changed(p) | Difference::Extra(p) => p,
    }
}

/// Every file under `dir`, relative to it; none if `dir` does not exist.
fn list_files(dir: &Path) -> Result<Vec<PathBuf>, Ros2Error> {
    let mut found = Vec::new();
    let mut pending = vec![PathBuf::new()];
    while let Some(rel) = pending.pop() {
        let abs = dir.join(&rel);
        let entries = match fs::read_dir(&abs) {
            Ok(entries) => entries,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => continue,
            Err(source) => return Err(Ros2Error::Io { path: abs, source }),
        };
        for entry in entries {
            let entry = entry.map_err(|source| Ros2Error::Io {
                path: abs.clone(),
                source,
            })?;
            let child = rel.join(entry.file_name());
            match entry.path().is_dir() {
                true => pending.push(child),
                false => found.push(child),
            }
        }
    }
    found.sort();
    Ok(found)
}

fn file(path: &str, contents: String) -> GeneratedFile {
    GeneratedFile {
        path: PathBuf::from(path),
        contents,
    }
}

/// Parses every message as a type of [`PACKAGE`]; references within the package must exist.
fn parse_package(msgs: &[MsgFile]) -> Result<BTreeMap<TypeName, MessageSpec>, Ros2Error> {
    let names = msgs.iter().map(|m| TypeName::new(PACKAGE, &m.name));
    let known: BTreeSet<TypeName> = names.collect::<Result<_, _>>()?;
    let mut specs = BTreeMap::new();
    for m in msgs {
        let name = TypeName::new(PACKAGE, &m.name)?;
        if specs.contains_key(&name) {
            return Err(Ros2Error::DuplicateType(name.to_string()));
        }
        let spec = parse_definition(&name, &m.text, &known)?;
        let local = spec
            .references()
            .find(|(_, t)| t.package == PACKAGE && !known.contains(t));
        if let Some((field, missing)) = local {
            return Err(Ros2Error::UnknownType {
                type_name: name.to_string(),
                field: field.name.clone(),
                missing: missing.to_string(),
            });
        }
        specs.insert(name, spec);
    }
    Ok(specs)
}

/// The other packages the messages refer to.
fn dependencies<'a>(specs: impl Iterator<Item = &'a MessageSpec>) -> BTreeSet<String> {
    let refs = specs.flat_map(|s| {
        s.references()
            .map(|(_, t)| t.package.clone())
            .collect::<Vec<_>>()
    });
    refs.filter(|p| p != PACKAGE).collect()
}

/// package.xml, format 3, of an interface package.
fn package_xml(deps: &BTreeSet<String>) -> String {
    let depends: String = deps
        .iter()
        .map(|d| format!("  <depend>{d}</depend>\n"))
        .collect();
    format!(
        r#"<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>{PACKAGE}</name>
  <version>{version}</version>
  <description>Message types of flatflow, a quadcopter control stack whose services exchange them (generated from its schemas/*.msg).</description>
  <maintainer email="maintainers@flatflow.invalid">flatflow maintainers</maintainer>
  <license>MIT</license>
  <license>Apache-2.0</license>

  <buildtool_depend>ament_cmake</buildtool_depend>
  <buildtool_depend>rosidl_default_generators</buildtool_depend>
{depends}
  <exec_depend>rosidl_default_runtime</exec_depend>

  <member_of_group>rosidl_interface_packages</member_of_group>

  <export>
    <build_type>ament_cmake</build_type>
  </export>
</package>
"#,
        version = env!("CARGO_PKG_VERSION"),
    )
}

/// CMakeLists.txt generating every message.
fn cmake_lists(msgs: &[MsgFile], deps: &BTreeSet<String>) -> String {
    let finds: String = deps
        .iter()
        .map(|d| format!("find_package({d} REQUIRED)\n"))
        .collect();
    let files: String = msgs
        .iter()
        .map(|m| format!("  \"msg/{}.msg\"\n", m.name))
        .collect();
    let dependencies = match deps.is_empty() {
        true => String::new(),
        false => format!(
            "  DEPENDENCIES {}\n",
            deps.iter().cloned().collect::<Vec<_>>().join(" ")
        ),
    };
    format!(
        "cmake_minimum_required(VERSION 3.8)\nproject({PACKAGE})\n\n\
         find_package(ament_cmake REQUIRED)\nfind_package(rosidl_default_generators REQUIRED)\n{finds}\n\
         rosidl_generate_interfaces(${{PROJECT_NAME}}\n{files}{dependencies})\n\n\
         ament_export_dependencies(rosidl_default_runtime)\nament_package()\n"
    )
}

/// README.md: where the package comes from and each message's type hash.
fn readme(specs: &BTreeMap<TypeName, MessageSpec>) -> String {
    let rows: String = specs
        .keys()
        .map(|name| format!("| `{name}` | {} |\n", readme_hash(name, specs)))
        .collect();
    format!(
        "# {PACKAGE}\n\n\
         The message types of flatflow as a ROS 2 interface package: put this directory in a ROS 2\n\
         workspace's `src/` and `colcon build` it.\n\n\
         Generated from flatflow's `schemas/*.msg` by the `flatflow-ros2` crate: do not edit, rewrite it\n\
         with `{REGENERATE}`.\n\n\
         The RIHS01 type hash of each message (REP-2011), computed as rosidl_generator_type_description\n\
         does; ROS 2 Jazzy and later show it, e.g. in rmw_zenoh's key expressions:\n\n\
         | type | hash |\n|---|---|\n{rows}"
    )
}

/// A message's hash for the README, or why there is none.
fn readme_hash(name: &TypeName, specs: &BTreeMap<TypeName, MessageSpec>) -> String {
    let closure = closure(name, specs);
    match closure.and_then(|types| Schema::new(name.clone(), types).ok()) {
        Some(schema) => format!("`{}`", TypeDescription::of(&schema).rihs01()),
        None => "(refers to another package's types)".to_owned(),
    }
}

/// `root` and every definition it needs, if `specs` holds them all.
fn closure(
    root: &TypeName,
    specs: &BTreeMap<TypeName, MessageSpec>,
) -> Option<BTreeMap<TypeName, MessageSpec>> {
    let mut found = BTreeMap::new();
    let mut queue = vec![root.clone()];
    while let Some(name) = queue.pop() {
        if found.contains_key(&name) {
            continue;
        }
        let spec = specs.get(&name)?;
        queue.extend(spec.references().map(|(_, t)| t.clone()));
        found.insert(name, spec.clone());
    }
    Some(found)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn msgs() -> Vec<MsgFile> {
        let msg = |name: &str, text: &str| MsgFile {
            name: name.into(),
            text: text.into(),
        };
        vec![
            msg("A", "flatflow_msgs/B b\nbuiltin_interfaces/Time t\n"),
            msg("B", "# b\nint8 x\n"),
        ]
    }

    #[test]
    fn the_package_lists_every_message_and_dependency() {
        let files = package_files(&msgs()).expect("generates");
        let paths: Vec<_> = files
            .iter()
            .map(|f| f.path.to_string_lossy().into_owned())
            .collect();
        assert_eq!(
            paths,
            [
                "package.xml",
                "CMakeLists.txt",
                "README.md",
                "msg/A.msg",
                "msg/B.msg"
            ]
        );
        let xml = &files[0].contents;
        for needle in [
            "<package format=\"3\">",
            "<buildtool_depend>rosidl_default_generators</buildtool_depend>",
            "<depend>builtin_interfaces</depend>",
            "<member_of_group>rosidl_interface_packages</member_of_group>",
        ] {
            assert!(xml.contains(needle), "{needle} in {xml}");
        }
        let cmake = &files[1].contents;
        assert!(
            cmake
                .contains("  \"msg/A.msg\"\n  \"msg/B.msg\"\n  DEPENDENCIES builtin_interfaces\n)"),
            "{cmake}"
        );
        assert!(files[2]
            .contents
            .contains("(refers to another package's types)"));
        assert!(files[2]
            .contents
            .contains("| `flatflow_msgs/msg/B` | `RIHS01_"));
        assert_eq!(files[4].contents, "# b\nint8 x\n");
    }

    #[test]
    fn a_missing_message_of_the_package_is_an_error() {
        let broken = [MsgFile {
            name: "A".into(),
            text: "C c\n".into(),
        }];
        assert!(matches!(
            package_files(&broken),
            Err(Ros2Error::UnknownType { .. })
        ));
    }

    #[test]
    fn the_diff_names_every_difference_and_writing_removes_them() {
        let dir = tempfile::tempdir().expect("temp dir");
        let files = package_files(&msgs()).expect("generates");
        let all_missing = diff_package(&files, dir.path()).expect("diffs");
        assert_eq!(all_missing.len(), files.len());
        assert!(all_missing
            .iter()
            .all(|d| matches!(d, Difference::Missing(_))));
        write_package(&files, dir.path()).expect("writes");
        assert_eq!(diff_package(&files, dir.path()).expect("diffs"), []);
        fs::write(dir.path().join("msg/B.msg"), "int8 y\n").expect("edit");
        fs::write(dir.path().join("msg/Old.msg"), "int8 z\n").expect("extra");
        fs::remove_file(dir.path().join("README.md")).expect("remove");
        let got = diff_package(&files, dir.path()).expect("diffs");
        let want = [
            Difference::Missing("README.md".into()),
            Difference::Changed("msg/B.msg".into()),
            Difference::Extra("msg/Old.msg".into()),
        ];
        assert_eq!(got, want);
        assert_eq!(got[2].to_string(), "not generated: msg/Old.msg");
        write_package(&files, dir.path()).expect("rewrites");
        assert_eq!(diff_package(&files, dir.path()).expect("diffs"), []);
    }

    #[test]
    fn the_embedded_files_are_the_fifteen_schemas() {
        let files = embedded_msg_files().expect("splits");
        assert_eq!(files.len(), 15);
        let seq = files
            .iter()
            .find(|f| f.name == "SeqStamp")
            .expect("SeqStamp");
        assert!(
            seq.text.starts_with("# Every flatflow message")
                && seq.text.ends_with("uint64 stamp_ns\n")
        );
    }
}
