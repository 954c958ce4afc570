//! The directory `docker stack deploy` reads: `stack.yaml`, the run file its config is made
//! from and `certs/`, whose files become its secrets. What compose's one-shot `setup` and
//! `certs` services make inside volumes, made here on the deploying machine instead; the
//! secrets then reach only the services that mount them, on whatever node they run.

use crate::stack::{stack_of, StackOptions, GROUND_ROUTER_HOST, RUN_FILE, VEHICLE_ROUTER};
use crate::SwarmError;
use serde_yaml::Value;
use std::path::{Path, PathBuf};

/// The stack file's name in the bundle.
pub const STACK_FILE: &str = "stack.yaml";

/// What [`write_bundle`] wrote.
#[derive(Debug, Clone)]
pub struct Bundle {
    /// The stack file, for `docker stack deploy -c`.
    pub stack: PathBuf,
    /// The services of the stack, in order.
    pub services: Vec<String>,
}

/// Reads a compose file with its merge keys (`<<: *service`) applied.
pub fn read_compose(path: &Path) -> Result<Value, SwarmError> {
    let text = std::fs::read_to_string(path).map_err(|source| SwarmError::Read {
        path: path.to_owned(),
        source,
    })?;
    let mut v: Value = serde_yaml::from_str(&text).map_err(|source| SwarmError::Parse {
        path: path.to_owned(),
        source,
    })?;
    v.apply_merge().map_err(|source| SwarmError::Parse {
        path: path.to_owned(),
        source,
    })?;
    Ok(v)
}

/// Writes into `dir` the stack of `compose`, the run file `run_toml` and fresh identities (a
/// new CA each time: swarm secrets cannot change under a deployed stack, so deploy a new
/// bundle after `docker stack rm`), and makes the bag directory `o.bags` if it is missing.
pub fn write_bundle(
    compose: &Path,
    dir: &Path,
    run_toml: &str,
    o: &StackOptions,
) -> Result<Bundle, SwarmError> {
    let stack = stack_of(&read_compose(compose)?, o)?;
    let write = |path: PathBuf, text: &str| {
        std::fs::create_dir_all(dir)
            .and_then(|()| std::fs::write(&path, text))
            .map_err(|source| SwarmError::Write { path, source })
    };
    write(dir.join(RUN_FILE), run_toml)?;
    // Swarm refuses a bind mount whose source is missing; made here, it is there when the
    // logger runs on this machine (on another node, make it there).
    std::fs::create_dir_all(&o.bags).map_err(|source| SwarmError::Write {
        path: o.bags.clone(),
        source,
    })?;
    let made = flatflow_secure::make_pipeline_identities(
        &dir.join("certs"),
        &[GROUND_ROUTER_HOST.to_string(), VEHICLE_ROUTER.to_string()],
    )?;
    let services: Vec<String> = (stack["services"].as_mapping().into_iter().flatten())
        .filter_map(|(k, _)| k.as_str().map(str::to_string))
        .collect();
    let identities = (stack["secrets"].as_mapping().into_iter().flatten())
        .filter_map(|(k, _)| k.as_str()?.rsplit_once('-').map(|(name, _)| name));
    for identity in identities {
        if !made.contains(&identity) {
            return Err(SwarmError::Compose(format!(
                "a service mounts the identity {identity:?}, which `flatflow certs` does not make"
            )));
        }
    }
    let yaml = serde_yaml::to_string(&stack).map_err(SwarmError::Render)?;
    let header = format!(
        "# Made by `flatflow swarm` from {}; deploy with\n#   docker stack deploy --resolve-image never -c {STACK_FILE} flatflow\n",
        compose.file_name().unwrap_or_default().to_string_lossy()
    );
    let stack_path = dir.join(STACK_FILE);
    write(stack_path.clone(), &(header + &yaml))?;
    Ok(Bundle {
        stack: stack_path,
        services,
    })
}
