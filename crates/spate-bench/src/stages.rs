//! Per-stage timing of solver steps: an [`Instant`]-based [`StageObserver`].
//!
//! The solver core has no clock; [`spate_sph::Solver::step_observed`] tells the observer
//! when each [`Stage`] begins and when the step ends, and [`StageClock`] measures the wall
//! time (and the process CPU time, from `getrusage`) between those calls. Its cost is two
//! clock reads per stage change, about ten per step, nothing per particle.

use crate::cpu::process_cpu_seconds;
use spate_sph::{Stage, StageObserver};
use std::time::Instant;

/// Accumulated wall and CPU seconds per stage over any number of steps.
#[derive(Clone, Debug)]
pub struct StageClock {
    current: Option<(Stage, Instant, f64)>,
    /// Wall seconds per stage, indexed by [`Stage::index`].
    pub wall: [f64; Stage::COUNT],
    /// Process CPU seconds (all threads) per stage, indexed by [`Stage::index`].
    pub cpu: [f64; Stage::COUNT],
    /// Steps observed (calls of `end_step`).
    pub steps: u64,
}

impl Default for StageClock {
    fn default() -> Self {
        StageClock {
            current: None,
            wall: [0.0; Stage::COUNT],
            cpu: [0.0; Stage::COUNT],
            steps: 0,
        }
    }
}

impl StageClock {
    /// Close the running stage at `now` / `cpu`.
    fn close(&mut self, now: Instant, cpu: f64) {
        if let Some((s, t0, c0)) = self.current.take() {
            self.wall[s.index()] += now.duration_since(t0).as_secs_f64();
            self.cpu[s.index()] += cpu - c0;
        }
    }

    /// Total wall seconds over every stage.
    pub fn total_wall(&self) -> f64 {
        self.wall.iter().sum()
    }

    /// Total CPU seconds over every stage.
    pub fn total_cpu(&self) -> f64 {
        self.cpu.iter().sum()
    }

    /// The stages that took any time, in [`Stage::ALL`] order.
    pub fn used(&self) -> Vec<Stage> {
        Stage::ALL
            .into_iter()
            .filter(|s| self.wall[s.index()] > 0.0)
            .collect()
    }
}

impl StageObserver for StageClock {
    fn enter(&mut self, stage: Stage) {
        let now = Instant::now();
        let cpu = process_cpu_seconds();
        self.close(now, cpu);
        self.current = Some((stage, now, cpu));
    }

    fn end_step(&mut self) {
        let now = Instant::now();
        let cpu = process_cpu_seconds();
        self.close(now, cpu);
        self.steps += 1;
    }
}

/// The stages shown as columns for a set of clocks: every stage any of them saw.
pub fn columns<'a>(clocks: impl IntoIterator<Item = &'a StageClock>) -> Vec<Stage> {
    let mut used = [false; Stage::COUNT];
    for c in clocks {
        for s in c.used() {
            used[s.index()] = true;
        }
    }
    Stage::ALL.into_iter().filter(|s| used[s.index()]).collect()
}

/// A table cell "seconds (percent of the total)".
pub fn cell(seconds: f64, total: f64) -> String {
    if !seconds.is_finite() {
        return "-".into();
    }
    format!("{seconds:.3} ({:.1} %)", 100.0 * seconds / total)
}

/// The CSV column names for the stages: `<stage>_wall_s` and `<stage>_cpu_s` for each.
pub fn csv_header() -> Vec<String> {
    Stage::ALL
        .iter()
        .flat_map(|s| {
            let n = s.name().replace(' ', "_");
            [format!("{n}_wall_s"), format!("{n}_cpu_s")]
        })
        .collect()
}

/// The CSV cells matching [`csv_header`].
pub fn csv_cells(c: &StageClock) -> Vec<String> {
    Stage::ALL
        .iter()
        .flat_map(|s| {
            [
                format!("{:.6}", c.wall[s.index()]),
                format!("{:.6}", c.cpu[s.index()]),
            ]
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn clock_attributes_time_to_the_running_stage() {
        let mut c = StageClock::default();
        c.enter(Stage::TimeStep);
        c.enter(Stage::Momentum);
        std::thread::sleep(std::time::Duration::from_millis(20));
        c.enter(Stage::Checks);
        c.end_step();
        assert_eq!(c.steps, 1);
        assert!(c.wall[Stage::Momentum.index()] >= 0.02);
        assert!(c.wall[Stage::Momentum.index()] <= c.total_wall());
        assert_eq!(c.wall[Stage::Density.index()], 0.0);
        assert!(c.used().contains(&Stage::Momentum));
        assert!(!c.used().contains(&Stage::Bed));
        assert_eq!(csv_header().len(), csv_cells(&c).len());
        assert_eq!(cell(1.0, 4.0), "1.000 (25.0 %)");
    }
}
