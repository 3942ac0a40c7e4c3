//! Tables printed to the terminal and written as CSV and Markdown, and the run header.

use anyhow::Context;
use std::fmt::Write as _;
use std::path::Path;

/// Print the exact command, the machine facts that matter for timings, and the commit.
pub fn print_header() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    println!("$ cargo run --release -p spate-bench -- {}", args.join(" "));
    let threads = rayon::current_num_threads();
    let cpus = std::thread::available_parallelism().map_or(0, |n| n.get());
    let load = crate::cpu::load_average().unwrap_or_else(|| "?".into());
    let git = |args: &[&str]| {
        std::process::Command::new("git")
            .args(args)
            .current_dir(env!("CARGO_MANIFEST_DIR"))
            .output()
            .ok()
            .filter(|o| o.status.success())
            .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string())
    };
    let mut commit = git(&["rev-parse", "--short", "HEAD"]).unwrap_or_else(|| "?".into());
    // the solver as built may differ from the commit: say which solver crates were modified
    if let Some(dirty) = git(&[
        "status",
        "--porcelain",
        "--",
        "../spate-sph",
        "../spate-scene",
    ]) {
        if !dirty.is_empty() {
            commit.push_str(" + uncommitted changes in spate-sph/spate-scene");
        }
    }
    let profile = if cfg!(debug_assertions) {
        "debug (timings meaningless: use --release)"
    } else {
        "release"
    };
    println!(
        "# build {profile}; commit {commit}; {cpus} CPUs; rayon default threads {threads}; load average {load}"
    );
    println!();
}

/// A table of text cells with a header row.
pub struct Table {
    /// Column names.
    pub header: Vec<String>,
    /// Rows, each with one cell per column.
    pub rows: Vec<Vec<String>>,
}

impl Table {
    /// An empty table with these column names.
    pub fn new(header: &[&str]) -> Self {
        Table {
            header: header.iter().map(|s| s.to_string()).collect(),
            rows: Vec::new(),
        }
    }

    /// Append a row (must have one cell per column).
    pub fn push(&mut self, row: Vec<String>) {
        debug_assert_eq!(row.len(), self.header.len());
        self.rows.push(row);
    }

    fn widths(&self) -> Vec<usize> {
        (0..self.header.len())
            .map(|c| {
                self.rows
                    .iter()
                    .map(|r| r[c].chars().count())
                    .chain([self.header[c].chars().count()])
                    .max()
                    .unwrap_or(0)
            })
            .collect()
    }

    /// Aligned plain text for the terminal (first column left-aligned, the rest right).
    pub fn to_text(&self) -> String {
        let w = self.widths();
        let mut s = String::new();
        let line = |s: &mut String, cells: &[String]| {
            for (c, cell) in cells.iter().enumerate() {
                if c == 0 {
                    let _ = write!(s, "{cell:<width$}", width = w[c]);
                } else {
                    let _ = write!(s, "  {cell:>width$}", width = w[c]);
                }
            }
            s.push('\n');
        };
        line(&mut s, &self.header);
        let rule: Vec<String> = w.iter().map(|n| "-".repeat(*n)).collect();
        line(&mut s, &rule);
        for r in &self.rows {
            line(&mut s, r);
        }
        s
    }

    /// A GitHub-flavoured Markdown table.
    pub fn to_markdown(&self) -> String {
        let mut s = String::new();
        let _ = writeln!(s, "| {} |", self.header.join(" | "));
        let align: Vec<&str> = (0..self.header.len())
            .map(|c| if c == 0 { "---" } else { "---:" })
            .collect();
        let _ = writeln!(s, "|{}|", align.join("|"));
        for r in &self.rows {
            let _ = writeln!(s, "| {} |", r.join(" | "));
        }
        s
    }
}

/// A CSV file: header and rows of already formatted cells (no quoting needed: no cell
/// contains a comma).
pub fn write_csv(path: &Path, header: &[&str], rows: &[Vec<String>]) -> anyhow::Result<()> {
    let mut s = header.join(",");
    s.push('\n');
    for r in rows {
        s.push_str(&r.join(","));
        s.push('\n');
    }
    std::fs::write(path, s).with_context(|| format!("cannot write {}", path.display()))
}

/// Write text to a file, naming it on failure.
pub fn write_text(path: &Path, text: &str) -> anyhow::Result<()> {
    std::fs::write(path, text).with_context(|| format!("cannot write {}", path.display()))
}

/// `4.60e5`-style scientific notation with three significant digits.
pub fn sci(x: f64) -> String {
    if !x.is_finite() {
        return format!("{x}");
    }
    format!("{x:.2e}")
}

/// A fraction as a percentage with enough digits for small errors (`0.130 %` → "0.130").
pub fn pct(x: f64) -> String {
    if !x.is_finite() {
        return format!("{x}");
    }
    let p = 100.0 * x;
    if p.abs() >= 10.0 {
        format!("{p:.1}")
    } else if p.abs() >= 0.1 {
        format!("{p:.3}")
    } else {
        format!("{p:.4}")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tables_and_numbers() {
        let mut t = Table::new(&["case", "n"]);
        t.push(vec!["a".into(), "10".into()]);
        assert_eq!(t.to_markdown(), "| case | n |\n|---|---:|\n| a | 10 |\n");
        assert_eq!(t.to_text(), "case   n\n----  --\na     10\n");
        assert_eq!(sci(460_000.0), "4.60e5");
        assert_eq!(pct(0.0013), "0.130");
        assert_eq!(pct(0.00085), "0.0850");
        assert_eq!(pct(0.25), "25.0");
    }
}
