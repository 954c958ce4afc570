//! The Foxglove layouts committed under docs/foxglove/, made from the topic constants so
//! they cannot name a topic the server does not serve: a 3D panel with each flight's paths
//! and vehicle frame, plots of the position error and of the commands, and the
//! controller's diagnostics. Open one in Foxglove: Layouts > Import from file.

use crate::review::{DIVERGENCE_TOPIC, ERROR_TOPIC, RECORDED, WHATIF};
use flatflow_msgs::{topics, viz};
use serde_json::{json, Map, Value};

/// Line colours of the flights, in order (Foxglove takes CSS colours).
const COLOURS: [&str; 4] = ["#4e98e2", "#f5774d", "#3fb37f", "#c86dd7"];

/// The layout for one replayed bag (no prefix).
pub fn replay() -> Value {
    layout(&[""], false)
}

/// The layout for a what-if review: the recording and the what-if, and their divergence.
pub fn review() -> Value {
    layout(&[RECORDED, WHATIF], true)
}

/// The layout for flights under `prefixes`.
pub fn layout(prefixes: &[&str], divergence: bool) -> Value {
    let mut scene_topics = Map::new();
    for (i, p) in prefixes.iter().enumerate() {
        let colour = COLOURS[i % COLOURS.len()];
        let paths = [
            (viz::FLOWN_PATH_TOPIC, colour),
            (viz::DESIRED_PATH_TOPIC, "#a0a0a0"),
            (viz::SHAPED_PATH_TOPIC, "#e0c040"),
        ];
        for (t, c) in paths {
            let style = json!({"visible": true, "lineWidth": 0.03, "gradient": [c, c]});
            scene_topics.insert(format!("{p}{t}"), style);
        }
    }
    let mut errors: Vec<Value> = prefixes
        .iter()
        .enumerate()
        .map(|(i, p)| {
            series(
                &format!("{p}{ERROR_TOPIC}.data"),
                COLOURS[i % COLOURS.len()],
            )
        })
        .collect();
    if divergence {
        errors.push(series(
            &format!("{WHATIF}{DIVERGENCE_TOPIC}.data"),
            "#808080",
        ));
    }
    let command = topics::COMMAND.name;
    let commands: Vec<Value> = (prefixes.iter().enumerate())
        .flat_map(|(i, p)| {
            let c = COLOURS[i % COLOURS.len()];
            ["phi_cmd_rad", "theta_cmd_rad", "zd_cmd_mps"]
                .map(|f| series(&format!("{p}{command}.{f}"), c))
        })
        .collect();
    let diag = format!("{}{}", prefixes[0], topics::CONTROLLER_DIAG.name);
    json!({
        "configById": {
            "3D!flights": {
                "followTf": viz::WORLD_FRAME,
                "followMode": "follow-none",
                "topics": scene_topics,
                "transforms": {"labelSize": 0.1, "axisScale": 0.3},
            },
            "Plot!error": {"title": "position error (m)", "paths": errors, "showLegend": true},
            "Plot!commands": {"title": "commands", "paths": commands, "showLegend": true},
            "RawMessages!diagnostics": {"topicPath": diag},
        },
        "globalVariables": {},
        "userNodes": {},
        "playbackConfig": {"speed": 1},
        "layout": {
            "first": "3D!flights",
            "second": {
                "first": "Plot!error",
                "second": {
                    "first": "Plot!commands",
                    "second": "RawMessages!diagnostics",
                    "direction": "column",
                    "splitPercentage": 60,
                },
                "direction": "column",
                "splitPercentage": 40,
            },
            "direction": "row",
            "splitPercentage": 55,
        },
    })
}

fn series(path: &str, colour: &str) -> Value {
    json!({"value": path, "enabled": true, "timestampMethod": "receiveTime", "color": colour})
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::Path;

    /// The committed layouts are the generated ones (`FLATFLOW_REGEN_LAYOUTS=1` rewrites them).
    #[test]
    fn the_committed_layouts_are_in_sync() {
        let docs = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../docs/foxglove");
        for (file, want) in [("replay.json", replay()), ("review.json", review())] {
            let path = docs.join(file);
            if std::env::var_os("FLATFLOW_REGEN_LAYOUTS").is_some() {
                let text = serde_json::to_string_pretty(&want).unwrap() + "\n";
                std::fs::create_dir_all(&docs)
                    .and_then(|_| std::fs::write(&path, text))
                    .unwrap();
            }
            let text = std::fs::read_to_string(&path).expect("a committed layout");
            let got: Value = serde_json::from_str(&text).expect("JSON");
            assert_eq!(
                got, want,
                "docs/foxglove/{file}: FLATFLOW_REGEN_LAYOUTS=1 rewrites it"
            );
        }
    }

    #[test]
    fn a_review_layout_plots_both_flights_and_their_divergence() {
        let text = review().to_string();
        for want in [
            "/recorded/viz/position_error.data",
            "/whatif/viz/divergence.data",
        ] {
            assert!(text.contains(want), "{want}");
        }
        assert!(text.contains("/whatif/controller/command.phi_cmd_rad"));
    }
}
