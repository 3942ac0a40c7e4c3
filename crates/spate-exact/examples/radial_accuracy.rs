//! Measures the accuracy of the radial dam-break reference: relative L1 differences between
//! successive refinements, mass conservation and run time.
//!
//! `cargo run --release -p spate-exact --example radial_accuracy -- [N0] [levels]`

use spate_exact::radial::RadialDamBreak;
use std::time::Instant;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let n0: usize = args.get(1).map_or(1000, |s| s.parse().expect("N0"));
    let levels: u32 = args.get(2).map_or(4, |s| s.parse().expect("levels"));
    for &(h_out, label) in &[(1.0, "wet (h_out = 1 m)"), (0.0, "dry (h_out = 0)")] {
        let t = [5.0, 15.0, 30.0];
        println!("case R0 = 1000 m, h_in = 10 m, {label}, r_max = 2000 m, t = {t:?}");
        let mut prev: Option<spate_exact::RadialSolution> = None;
        for l in 0..levels {
            let n = n0 << l;
            let cfg = RadialDamBreak::new(9.81, 1000.0, 10.0, h_out, 2000.0, n).unwrap();
            let start = Instant::now();
            let sol = cfg.solve(&t).unwrap();
            let secs = start.elapsed().as_secs_f64();
            let last = sol.profiles.last().unwrap();
            let mass_err = (last.volume + last.outflow - sol.initial_volume) / sol.initial_volume;
            print!(
                "  N = {n:6}: {:6} steps, {secs:6.2} s, mass drift {mass_err:+.2e}, clipped {:.1e}",
                sol.steps, sol.clipped_mass
            );
            if let Some(p) = &prev {
                let d: Vec<String> = p
                    .profiles
                    .iter()
                    .zip(&sol.profiles)
                    .map(|(a, b)| format!("{:.3e}", a.rel_l1_difference(b)))
                    .collect();
                print!(", rel L1(N/2 vs N) at t = {t:?}: {}", d.join(" "));
            }
            println!();
            prev = Some(sol);
        }
    }
}
