//! The log of a `flatflow` process: to stderr, and zenoh's access-control decisions heard
//! where they are wanted.

use crate::denied::Denials;
use tracing_subscriber::layer::SubscriberExt;
use tracing_subscriber::util::SubscriberInitExt;
use tracing_subscriber::{EnvFilter, Layer};

/// The log level of `-v` given `verbose` times: warnings, info, then debug.
pub fn level(verbose: u8) -> &'static str {
    match verbose {
        0 => "warn",
        1 => "info",
        _ => "debug",
    }
}

/// Logs to stderr at [`level`] (RUST_LOG overrides it). With `hear_denials`, also hears
/// zenoh's access control (at trace level, whatever the log level) for
/// [`Denials::of_process`].
pub fn init(verbose: u8, hear_denials: bool) {
    let filter =
        EnvFilter::try_from_default_env().unwrap_or_else(|_| EnvFilter::new(level(verbose)));
    let log = tracing_subscriber::fmt::layer()
        .with_writer(std::io::stderr)
        .with_filter(filter);
    let denials = hear_denials.then(|| Denials::of_process().layer());
    let _ = tracing_subscriber::registry()
        .with(log)
        .with(denials)
        .try_init();
}

#[cfg(test)]
mod tests {
    #[test]
    fn each_v_raises_the_level_up_to_debug() {
        let levels: Vec<&str> = (0..4).map(super::level).collect();
        assert_eq!(levels, ["warn", "info", "debug", "debug"]);
    }
}
