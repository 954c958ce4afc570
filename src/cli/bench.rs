//! `flatflow bench NAME`: the benchmark harness, run with this binary as the flights' one.

use super::Bar;
use anyhow::{Context, Result};

pub fn main(args: flatflow_bench::BenchArgs) -> Result<()> {
    let exe = std::env::current_exe().context("the path of this flatflow binary")?;
    let written = flatflow_bench::bench(&args, exe, &mut Bar::new("runs"))?;
    print!("{}", written.text);
    let mut files = vec![written.json, written.markdown];
    files.extend(written.svg);
    files.extend(written.updated);
    let files: Vec<String> = files.iter().map(|f| f.display().to_string()).collect();
    eprintln!("wrote {}", files.join(", "));
    Ok(())
}
