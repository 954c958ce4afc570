//! A topic tool on a listener's bus: what `flatflow topic echo | hz | delay` runs and prints
//! (the tools themselves are [`crate::topic`]'s).

use crate::endpoint::Endpoint;
use crate::topic::{self, ToolError};
use flatflow_bus::Bus;
use flatflow_bus_iceoryx2::IceoryxBus;
use flatflow_bus_zenoh::ZenohBus;
use std::io::Write;
use std::time::Duration;

/// What a tool does with a topic.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Tool {
    /// Print its messages as they arrive, until this many (or forever).
    Echo {
        /// Messages to print.
        count: Option<u64>,
    },
    /// Its rate, per window.
    Hz(Windows),
    /// Its messages' age on arrival, per window.
    Delay(Windows),
}

/// The windows a tool measures over.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Windows {
    /// Length of one, s.
    pub window_s: f64,
    /// How many.
    pub windows: u64,
}

impl Windows {
    /// The window's length, if it is one a tool can measure over (10 ms to an hour).
    pub fn window(&self) -> Result<Duration, ToolError> {
        let w = self.window_s;
        if !(w.is_finite() && (0.01..=3600.0).contains(&w)) {
            return Err(ToolError::Window(w));
        }
        Ok(Duration::from_secs_f64(w))
    }
}

impl Tool {
    /// An error if the tool's windows are not ones it can measure over.
    pub fn check(&self) -> Result<(), ToolError> {
        match self {
            Tool::Hz(w) | Tool::Delay(w) => w.window().map(drop),
            Tool::Echo { .. } => Ok(()),
        }
    }
}

/// Runs `tool` on `topic` where `endpoint` listens, each line to `out`: JSON with `json`,
/// else for a person.
pub fn run(
    endpoint: &Endpoint,
    topic: &str,
    tool: Tool,
    json: bool,
    out: &mut impl Write,
) -> Result<(), ToolError> {
    tool.check()?;
    endpoint.prepare();
    match endpoint {
        Endpoint::Iceoryx2 { namespace } => {
            on(&IceoryxBus::new(namespace)?, topic, tool, json, out)
        }
        Endpoint::Zenoh(o) => on(&ZenohBus::open(o)?, topic, tool, json, out),
        Endpoint::Inproc => Err(ToolError::Inproc),
    }
}

fn on<B: Bus>(
    bus: &B,
    topic: &str,
    tool: Tool,
    json: bool,
    out: &mut impl Write,
) -> Result<(), ToolError> {
    match tool {
        Tool::Echo { count } => topic::echo(bus, topic, count, json, out).map(drop),
        Tool::Hz(w) => {
            let each = |r: &topic::Rate| {
                let j = serde_json::json!({ "topic": topic, "messages": r.messages, "window_s": r.window_s, "hz": r.hz });
                window_line(out, topic, json, &j, &r.human())
            };
            topic::hz(bus, topic, w.window()?, w.windows, each).map(drop)
        }
        Tool::Delay(w) => {
            let each = |d: &topic::Delay| {
                let j = serde_json::json!({ "topic": topic, "delay": d });
                window_line(out, topic, json, &j, &d.human())
            };
            topic::delay(bus, topic, w.window()?, w.windows, each).map(drop)
        }
    }
}

/// One window's line: `j` with `json`, else `topic: human`.
fn window_line(
    out: &mut impl Write,
    topic: &str,
    json: bool,
    j: &serde_json::Value,
    human: &str,
) -> Result<(), ToolError> {
    match json {
        true => writeln!(out, "{j}")?,
        false => writeln!(out, "{topic}: {human}")?,
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_window_out_of_range_is_refused_before_listening() {
        for bad in [0.0, 0.001, 3601.0, f64::NAN, f64::INFINITY] {
            let w = Windows {
                window_s: bad,
                windows: 1,
            };
            assert!(matches!(w.window(), Err(ToolError::Window(_))), "{bad}");
            let mut out = Vec::new();
            let e = run(
                &Endpoint::Inproc,
                "/plant/clock",
                Tool::Hz(w),
                false,
                &mut out,
            );
            assert!(matches!(e, Err(ToolError::Window(_))), "{bad}: {e:?}");
        }
        let ok = Windows {
            window_s: 0.5,
            windows: 1,
        };
        assert_eq!(ok.window().unwrap(), Duration::from_millis(500));
        let e = run(
            &Endpoint::Inproc,
            "/plant/clock",
            Tool::Hz(ok),
            false,
            &mut Vec::new(),
        );
        assert_eq!(
            e.unwrap_err().to_string(),
            "the topic tools listen on iceoryx2 or zenoh"
        );
    }

    #[test]
    fn a_window_line_is_json_or_the_topic_and_its_words() {
        let j = serde_json::json!({ "topic": "/plant/clock", "hz": 10.0 });
        let mut out = Vec::new();
        window_line(&mut out, "/plant/clock", true, &j, "10.00 Hz").unwrap();
        window_line(&mut out, "/plant/clock", false, &j, "10.00 Hz").unwrap();
        let text = String::from_utf8(out).unwrap();
        assert_eq!(text, format!("{j}\n/plant/clock: 10.00 Hz\n"));
    }
}
