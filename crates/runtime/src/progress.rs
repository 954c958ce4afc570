//! Progress of a batch of flights drawn for a person: a bar on the terminal, or plain lines.

use crate::flight::Progress;

/// A progress bar of flights: [`Progress`], drawn on stderr (hidden where it is no terminal).
pub struct Bar(indicatif::ProgressBar);

impl Bar {
    /// An empty bar counting `unit`s (its length comes with the first flight).
    pub fn new(unit: &str) -> Self {
        let template = format!("{{bar:40}} {{pos}}/{{len}} {unit}  {{msg}}  [{{elapsed_precise}}]");
        let style = indicatif::ProgressStyle::with_template(&template).expect("static template");
        Self(indicatif::ProgressBar::new(0).with_style(style))
    }
}

impl Progress for Bar {
    fn start(&mut self, total: usize) {
        self.0.set_length(total as u64);
    }
    fn flying(&mut self, what: &str) {
        self.0.set_message(what.to_string());
    }
    fn note(&mut self, line: &str) {
        self.0.println(line);
    }
    fn flown(&mut self) {
        self.0.inc(1);
    }
    fn finish(&mut self) {
        self.0.finish_with_message("flights done");
    }
}

/// Progress said as plain lines on stdout: the notes only.
pub struct Lines;

impl Progress for Lines {
    fn note(&mut self, line: &str) {
        println!("{line}");
    }
}
