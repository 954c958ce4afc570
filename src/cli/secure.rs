//! `flatflow certs` and `flatflow acl`: identities and the router's access-control policy.

use anyhow::{Context, Result};
use clap::Args;
use std::path::PathBuf;

/// Arguments of `flatflow certs`.
#[derive(Debug, Args)]
pub struct CertsArgs {
    /// Directory for the CA (`ca/`) and one identity per service and the router
    /// (`<name>/ca.pem, cert.pem, key.pem`); existing files are replaced.
    pub dir: PathBuf,
    /// More names or addresses the router is reached by (its certificate lists them; a
    /// client checks the one it connects to); repeatable. Always: router, localhost, 127.0.0.1.
    #[arg(long)]
    pub router_host: Vec<String>,
}

/// Makes a CA and the identities of every service, the viewer and the router.
pub fn certs(a: CertsArgs) -> Result<()> {
    let names = flatflow_secure::make_pipeline_identities(&a.dir, &a.router_host)
        .with_context(|| format!("making identities in {}", a.dir.display()))?;
    println!(
        "made a CA and {} identities in {} ({})",
        names.len(),
        a.dir.display(),
        names.join(", ")
    );
    Ok(())
}

/// Arguments of `flatflow acl`.
#[derive(Debug, Args)]
pub struct AclArgs {
    /// A namespace the policy covers; repeatable (a fleet: one per vehicle).
    #[arg(long, default_value = "default")]
    pub namespace: Vec<String>,
}

/// The namespaces as the policy takes them.
fn namespaces(v: &[String]) -> Vec<&str> {
    v.iter().map(String::as_str).collect()
}

/// Prints the router's access-control policy (zenoh's `access_control` block, JSON).
pub fn acl(a: AclArgs) -> Result<()> {
    let policy = flatflow_secure::pipeline_policy(&namespaces(&a.namespace))?;
    println!("{}", serde_json::to_string_pretty(&policy)?);
    Ok(())
}
