//! A benchmark's result and the three files it is written to, plus its block of the
//! benchmarks file.

use crate::run::RunArgs;
use crate::{BenchError, Machine, Result};
use flatflow_analysis::{draw_point_chart, PointChart, PointGroup};
use std::path::{Path, PathBuf};

/// What a benchmark found.
#[derive(Debug, Clone)]
pub struct Outcome {
    /// The command that regenerates it, as a user types it (`flatflow bench NAME ...`).
    pub command: String,
    /// Every figure, for NAME.json.
    pub figures: serde_json::Value,
    /// The markdown table (analysis's `table::Table`).
    pub table: String,
    /// One line against the benchmark's target: met or missed, with what was measured.
    pub verdict: String,
    /// The chart drawn to NAME.svg, if the benchmark has one.
    pub chart: Option<PointChart>,
}

/// The files a benchmark wrote.
#[derive(Debug, Clone)]
pub struct Written {
    /// NAME.json.
    pub json: PathBuf,
    /// NAME.md.
    pub markdown: PathBuf,
    /// NAME.svg, when there was a chart.
    pub svg: Option<PathBuf>,
    /// The benchmarks file whose block was replaced, if any.
    pub updated: Option<PathBuf>,
    /// NAME.md's text.
    pub text: String,
}

/// Writes `outcome` under `dir` and, when `benchmarks` is given, into its block there.
pub fn write(
    name: &str,
    outcome: &Outcome,
    machine: &Machine,
    dir: &Path,
    benchmarks: Option<&Path>,
) -> Result<Written> {
    let json = dir.join(format!("{name}.json"));
    let all = serde_json::json!({
        "benchmark": name,
        "command": outcome.command,
        "machine": machine,
        "verdict": outcome.verdict,
        "figures": outcome.figures,
    });
    let text = serde_json::to_string_pretty(&all).expect("JSON values serialize") + "\n";
    write_file(&json, &text)?;
    let svg = match &outcome.chart {
        Some(chart) => {
            let path = dir.join(format!("{name}.svg"));
            draw_point_chart(&path, chart)?;
            Some(path)
        }
        None => None,
    };
    let text = markdown(outcome, machine, svg.as_deref());
    let markdown = dir.join(format!("{name}.md"));
    write_file(&markdown, &text)?;
    if let Some(path) = benchmarks {
        update_file(path, name, &text)?;
    }
    Ok(Written {
        json,
        markdown,
        svg,
        updated: benchmarks.map(Path::to_owned),
        text,
    })
}

/// Replaces the block `name` of the benchmarks file `path` by `text`.
fn update_file(path: &Path, name: &str, text: &str) -> Result<()> {
    let old =
        std::fs::read_to_string(path).map_err(|e| BenchError::io(path.display().to_string(), e))?;
    let new = update_block(&old, name, text).ok_or_else(|| BenchError::NoBlock {
        path: path.to_owned(),
        name: name.to_owned(),
    })?;
    write_file(path, &new)
}

/// NAME.md: the command and machine, the table, the verdict, and the chart's path as written
/// (relative to the current directory, the repository's root for BENCHMARKS.md, if relative).
fn markdown(outcome: &Outcome, machine: &Machine, svg: Option<&Path>) -> String {
    let mut text = format!("Command: `{}`. Machine: {machine}.", outcome.command);
    if let Some(svg) = svg {
        let file = svg.file_name().unwrap_or_default().to_string_lossy();
        text += &format!(" Chart: [{file}]({}).", svg.display());
    }
    text += "\n\n";
    text += &outcome.table;
    text += &format!("\nVerdict: {}\n", outcome.verdict);
    text
}

/// `document` with the text between `<!-- bench:NAME -->` and `<!-- /bench:NAME -->` (each
/// on a line of its own) replaced by `block`; `None` when the markers are missing.
pub fn update_block(document: &str, name: &str, block: &str) -> Option<String> {
    let open = format!("<!-- bench:{name} -->\n");
    let close = format!("<!-- /bench:{name} -->");
    let start = document.find(&open)? + open.len();
    let end = start + document[start..].find(&close)?;
    Some(format!("{}{block}{}", &document[..start], &document[end..]))
}

/// Writes `text` to `path`, making its directory first.
pub fn write_file(path: &Path, text: &str) -> Result<()> {
    let dir = path.parent().filter(|d| !d.as_os_str().is_empty());
    dir.map_or(Ok(()), std::fs::create_dir_all)
        .and_then(|()| std::fs::write(path, text))
        .map_err(|e| BenchError::io(path.display().to_string(), e))
}

/// A chart whose colour `i` is `legend[i]`; none when no group has a point to draw.
pub fn point_chart(
    title: &str,
    y_desc: &str,
    groups: Vec<PointGroup>,
    legend: &[&str],
) -> Option<PointChart> {
    groups
        .iter()
        .any(|g| !g.values.is_empty())
        .then(|| PointChart {
            title: title.into(),
            y_desc: y_desc.into(),
            groups,
            legend: (legend.iter().enumerate())
                .map(|(i, l)| (l.to_string(), i))
                .collect(),
        })
}

/// A chart's group: `values` as points in colour `colour`.
pub fn group(label: String, colour: usize, values: Vec<f64>) -> PointGroup {
    PointGroup {
        label,
        colour,
        values,
        interval: None,
    }
}

/// A `flatflow bench NAME ...` command line, built option by option, each value a shell word.
pub struct CommandLine(String);

impl CommandLine {
    /// `flatflow bench NAME`.
    pub fn new(name: &str) -> Self {
        CommandLine(format!("flatflow bench {name}"))
    }

    /// With `flag VALUE`.
    pub fn arg(mut self, flag: &str, value: impl ToString) -> Self {
        self.0 += &format!(" {flag} {}", shell_word(&value.to_string()));
        self
    }

    /// With `flag VALUE` if there is a value.
    pub fn opt<T: ToString>(self, flag: &str, value: Option<T>) -> Self {
        match value {
            Some(v) => self.arg(flag, v),
            None => self,
        }
    }

    /// With `flag` alone.
    pub fn flag(mut self, flag: &str) -> Self {
        self.0 += &format!(" {flag}");
        self
    }

    /// The line, ending with the flights' run arguments (after `--`, the options' end).
    pub fn run_args(self, r: &RunArgs) -> String {
        let mut line = self.opt("--rt-priority", r.rt_priority).0;
        if !r.run.is_empty() {
            let words: Vec<String> = r.run.iter().map(|a| shell_word(a)).collect();
            line += &format!(" -- {}", words.join(" "));
        }
        line
    }

    /// The line.
    pub fn finish(self) -> String {
        self.0
    }
}

/// `arg` as one word of a POSIX shell: as it is when every character is plain, else quoted.
pub fn shell_word(arg: &str) -> String {
    let plain = |c: char| c.is_ascii_alphanumeric() || "-_./=:,+@%".contains(c);
    match !arg.is_empty() && arg.chars().all(plain) {
        true => arg.to_owned(),
        false => format!("'{}'", arg.replace('\'', r"'\''")),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_block_is_replaced_between_its_markers_only() {
        let doc = "# B\n<!-- bench:a -->\nold\n<!-- /bench:a -->\n<!-- bench:b -->\nx\n<!-- /bench:b -->\n";
        let new = update_block(doc, "a", "new\n").unwrap();
        assert_eq!(
            new,
            "# B\n<!-- bench:a -->\nnew\n<!-- /bench:a -->\n<!-- bench:b -->\nx\n<!-- /bench:b -->\n"
        );
        assert_eq!(update_block(doc, "c", "new\n"), None);
        assert_eq!(update_block("<!-- bench:a -->\nno end", "a", ""), None);
    }

    #[test]
    fn a_command_line_quotes_what_a_shell_would_split() {
        let run = RunArgs {
            rt_priority: Some(50),
            run: vec!["--bag-note".into(), "a b".into(), "it's".into()],
        };
        let line = CommandLine::new("soak")
            .arg("--keep", "/tmp/my dir")
            .opt("--loops", None::<u32>)
            .flag("--quick")
            .run_args(&run);
        assert_eq!(
            line,
            "flatflow bench soak --keep '/tmp/my dir' --quick --rt-priority 50 -- --bag-note \
             'a b' 'it'\\''s'"
        );
        assert_eq!(shell_word(""), "''");
    }
}
