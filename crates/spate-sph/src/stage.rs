//! Stages of one solver step, reported to an observer so that a caller can time them.
//!
//! The solver core never reads a clock: [`crate::Solver::step_observed`] only tells a
//! [`StageObserver`] when each stage begins ([`StageObserver::enter`]) and when the step is
//! over ([`StageObserver::end_step`]). The observer measures time (or anything else) itself.
//! The cost is a handful of dynamic calls per step and nothing per particle, and the
//! observer cannot change the results: [`crate::Solver::step`] runs the same code with
//! [`NoObserver`].
//!
//! A stage lasts from its `enter` to the next `enter` (or to `end_step`). A stage can be
//! entered more than once per step: neighbour lists are built at the start of the step and,
//! when the depth solve widens its search, inside [`Stage::Density`]; each build is reported
//! as [`Stage::Neighbours`] and followed by an `enter` of the enclosing stage again.

/// One stage of a solver step.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Stage {
    /// The time step: Courant limit (and the wall limit), cut to the next output time.
    TimeStep,
    /// Checking and (re)building neighbour lists, wherever in the step it happens.
    Neighbours,
    /// Bed interpolation at the fluid particles (Shepard elevation, gradient, Hessian).
    Bed,
    /// Accelerations and continuity rate: the pair sweep, ghosts, friction, bed source.
    Momentum,
    /// Kick and drift (leap-frog), density predictor and particle removals.
    Integrate,
    /// The depth / smoothing-length solve (Newton–Raphson or predictor), excluding list
    /// builds.
    Density,
    /// After the depth is final: α (the grad-h factor Ω) and the MUSCL gradients.
    Gradients,
    /// Buffer-zone update of open boundaries.
    OpenBoundaries,
    /// Time and counters, and the check that every value is finite.
    Checks,
    /// Splitting and merging of particles (variable resolution) and the family velocity
    /// correction.
    Refinement,
}

impl Stage {
    /// Every stage, in the order of [`Stage::index`].
    pub const ALL: [Stage; 10] = [
        Stage::TimeStep,
        Stage::Neighbours,
        Stage::Bed,
        Stage::Momentum,
        Stage::Integrate,
        Stage::Density,
        Stage::Gradients,
        Stage::OpenBoundaries,
        Stage::Checks,
        Stage::Refinement,
    ];

    /// Number of stages (the length of [`Stage::ALL`]).
    pub const COUNT: usize = Stage::ALL.len();

    /// A dense index `0..Stage::COUNT`, for observers that keep one slot per stage.
    pub fn index(self) -> usize {
        self as usize
    }

    /// A short lower-case name for tables and logs (`"time step"`, `"neighbours"`, ...).
    pub fn name(self) -> &'static str {
        match self {
            Stage::TimeStep => "time step",
            Stage::Neighbours => "neighbours",
            Stage::Bed => "bed",
            Stage::Momentum => "momentum",
            Stage::Integrate => "integrate",
            Stage::Density => "density",
            Stage::Gradients => "gradients",
            Stage::OpenBoundaries => "open boundaries",
            Stage::Checks => "checks",
            Stage::Refinement => "refinement",
        }
    }
}

impl std::fmt::Display for Stage {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// Told by [`crate::Solver::step_observed`] when each stage of a step begins and when the
/// step ends. Implementations measure time themselves (the solver core has no clock).
pub trait StageObserver {
    /// Stage `stage` begins now (and the previous one, if any, ends).
    fn enter(&mut self, stage: Stage);

    /// The step is over (called once per step, also when the step fails). The default does
    /// nothing.
    fn end_step(&mut self) {}
}

/// An observer that does nothing; what [`crate::Solver::step`] uses.
#[derive(Clone, Copy, Debug, Default)]
pub struct NoObserver;

impl StageObserver for NoObserver {
    #[inline(always)]
    fn enter(&mut self, _stage: Stage) {}
}

/// An observer that records the sequence of stages (for tests and diagnostics): every
/// `enter` is pushed, and `end_step` pushes `None`.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct StageLog {
    /// The stages entered, in order, with `None` marking the end of each step.
    pub events: Vec<Option<Stage>>,
}

impl StageObserver for StageLog {
    fn enter(&mut self, stage: Stage) {
        self.events.push(Some(stage));
    }

    fn end_step(&mut self) {
        self.events.push(None);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Fluid, Params, Solver, Stabilisation, State, Vector};

    /// A 1-D wet dam break of 120 particles (10 m | 5 m), LF + MUSCL, NR every step.
    fn dam_break() -> (Solver<1>, State<1>) {
        let dx = 1.0;
        let mut f = Fluid::<1>::default();
        for k in 0..120 {
            let x = k as f64 * dx;
            let rho = if x < 60.0 { 10_000.0 } else { 5_000.0 };
            f.id.push(k);
            f.x.push(Vector::<1>::new(x));
            f.v.push(Vector::<1>::zeros());
            f.v_half.push(Vector::<1>::zeros());
            f.mass.push(rho * dx);
            f.rho.push(rho);
            f.rho0.push(rho);
            f.h.push(1.2 * dx);
            f.h0.push(1.2 * dx);
        }
        let params = Params {
            g: 9.81,
            rho_w: 1000.0,
            stabilisation: Stabilisation::LaxFriedrichs,
            muscl: true,
            h_coefficient: 1.2,
            nr_tolerance: 1e-3,
            nr_max_iterations: 50,
            nr_every_steps: 1,
            variable_dt: true,
            dt_max: 10.0,
            courant: 0.4,
            dt_min: 1e-9,
            output_interval: 0.5,
            end_time: 100.0,
            flat_manning: 0.0,
            friction_min_depth: 0.001,
            h_cap_factor: 100.0,
            domain_min: vec![-5.0],
            domain_max: vec![125.0],
            bed_balance: Default::default(),
            bed_lattice: true,
            exact_bed: None,
            film_absorption: true,
            wall_shapes: Vec::new(),
            refinement: None,
        };
        let mut st = State::at_start(f);
        let mut solver = Solver::new(params, false, &st);
        solver.initialise(&mut st);
        (solver, st)
    }

    fn bits(st: &State<1>) -> Vec<u64> {
        let f = &st.fluid;
        let mut out: Vec<u64> = (0..f.len())
            .flat_map(|i| {
                [
                    f.x[i][0],
                    f.v[i][0],
                    f.v_half[i][0],
                    f.rho[i],
                    f.h[i],
                    f.alpha[i],
                    f.mass[i],
                ]
            })
            .map(f64::to_bits)
            .collect();
        out.extend([st.time.to_bits(), st.dt_prev.to_bits(), st.step]);
        out
    }

    #[test]
    fn step_observed_gives_the_same_bits_as_step_and_reports_every_step() {
        let (mut plain, mut a) = dam_break();
        let (mut observed, mut b) = dam_break();
        let mut log = StageLog::default();
        for _ in 0..40 {
            let ra = plain.step(&mut a).unwrap();
            let rb = observed.step_observed(&mut b, &mut log).unwrap();
            assert_eq!(ra, rb);
            assert_eq!(bits(&a), bits(&b), "step {}", a.step);
        }
        // one end marker per step; each step starts with the time step and ends with the
        // checks, and passes through momentum, integrate, density and gradients in order
        let steps: Vec<&[Option<Stage>]> = log.events.split(|e| e.is_none()).collect();
        assert_eq!(steps.len(), 41, "40 steps and the empty tail");
        for s in &steps[..40] {
            assert_eq!(s.first(), Some(&Some(Stage::TimeStep)));
            assert_eq!(s.last(), Some(&Some(Stage::Checks)));
            let main: Vec<Stage> = s
                .iter()
                .flatten()
                .copied()
                .filter(|&x| x != Stage::Neighbours)
                .collect();
            let mut dedup = main.clone();
            dedup.dedup();
            assert_eq!(
                dedup,
                [
                    Stage::TimeStep,
                    Stage::Momentum,
                    Stage::Integrate,
                    Stage::Density,
                    Stage::Gradients,
                    Stage::Checks
                ]
            );
            // every neighbour check or build is followed by the stage it interrupted
            for w in s.windows(2) {
                if w[0] == Some(Stage::Neighbours) {
                    assert!(matches!(
                        w[1],
                        Some(Stage::Momentum | Stage::Density | Stage::Neighbours)
                    ));
                }
            }
        }
    }

    #[test]
    fn indices_are_dense_and_names_distinct() {
        for (k, s) in Stage::ALL.iter().enumerate() {
            assert_eq!(s.index(), k);
        }
        let mut names: Vec<&str> = Stage::ALL.iter().map(|s| s.name()).collect();
        names.sort_unstable();
        names.dedup();
        assert_eq!(names.len(), Stage::COUNT);
    }
}
