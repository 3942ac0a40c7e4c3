//! Prints the reference numbers of the analytic solutions (SCHEME.md §13.1–§13.4) to
//! full precision, for quoting in notes.
//!
//! `cargo run -p spate-exact --example reference_numbers`

use spate_exact::{Exact1D, Exact2D, HumpFlow, Parabola, Ritter, Stoker, ThackerPlanar, G_SPATE};

fn main() {
    let s = Stoker::new(G_SPATE, 10.0, 5.0, 1000.0).unwrap();
    println!("Stoker hl = 10, hr = 5, g = {G_SPATE}:");
    println!(
        "  h_m = {:.10} m, u_m = {:.10} m/s",
        s.middle_depth(),
        s.middle_velocity()
    );
    println!(
        "  shock {:.10} m/s, head {:.10} m/s, tail {:.10} m/s",
        s.shock_speed(),
        s.head_speed(),
        s.tail_speed()
    );
    println!(
        "  t = 50 s: shock at {:.4} m, head at {:.4} m, tail at {:.4} m",
        s.shock_position(50.0),
        s.head_position(50.0),
        s.tail_position(50.0)
    );
    let r = Ritter::new(G_SPATE, 10.0, 1000.0).unwrap();
    println!("Ritter hl = 10:");
    println!(
        "  front speed {:.10} m/s, head {:.10} m/s, dam depth {:.10} m",
        r.front_speed(),
        r.head_speed(),
        r.dam_depth()
    );
    for t in [10.0, 20.0, 30.0, 50.0] {
        println!("  t = {t}: front at {:.4} m", r.front_position(t));
    }
    let th = ThackerPlanar::seed_case(G_SPATE).unwrap();
    println!("Thacker a = 3000, h0 = 10, zeta = 1500, centre (5000, 5000):");
    println!(
        "  omega = {:.10e} 1/s, T = {:.6} s, zeta*omega = {:.8} m/s",
        th.omega(),
        th.period(),
        th.zeta * th.omega()
    );
    println!(
        "  eta(x = 3000) = {:.8}, eta(x = 10000) = {:.8}, v0 = {:.8}",
        th.initial_surface(3000.0, 0.0),
        th.initial_surface(10_000.0, 0.0),
        th.initial_velocity()[1]
    );
    println!(
        "  depth at basin centre {:.10} m; volume {:.6e} m3; depth at centre at T/3: {:.10}",
        th.depth_at_basin_centre(),
        th.volume(),
        th.depth(5000.0, 5000.0, th.period() / 3.0)
    );
    let bump = Parabola::SWE_SPHYSICS_HUMP;
    let bed = move |x: f64| bump.elevation(x);
    let flows = [
        (
            "3c supercritical, 0.1 m at 4 m/s",
            HumpFlow::supercritical(G_SPATE, bed, (0.0, 10.0), 0.1, 4.0),
        ),
        (
            "subcritical, q = 0.18, 0.5 m downstream",
            HumpFlow::subcritical(G_SPATE, bed, (0.0, 10.0), 0.18, 0.5),
        ),
        (
            "transcritical, q = 0.18",
            HumpFlow::transcritical(G_SPATE, bed, (0.0, 10.0), 0.18),
        ),
    ];
    for (name, f) in flows {
        let f = f.unwrap();
        println!("Hump {name}:");
        println!(
            "  E = {:.6} m, d_c = {:.6} m; depth at x = 0 / 5 / 10: {:.6} / {:.6} / {:.6} m; crest surface {:.6} m, crest velocity {:.6} m/s",
            f.energy(),
            f.critical_depth(),
            f.depth(0.0, 0.0),
            f.depth(5.0, 0.0),
            f.depth(10.0, 0.0),
            f.surface(5.0, 0.0),
            f.velocity(5.0, 0.0)
        );
    }
}
