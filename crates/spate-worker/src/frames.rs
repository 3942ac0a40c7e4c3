//! Turning a solver state into a neutral output [`Frame`].

use spate_output::Frame;
use spate_sph::State;

/// The frame of `state` at its current time.
///
/// Columns: 1-D `x,u,depth,h,mass,elevation,surface,id`; 2-D
/// `x,y,u,v,depth,h,mass,elevation,surface,id`. `depth = ρ/ρw`; `elevation` is the bed
/// elevation at the particle (the bottom particles' interpolation when the scene has a bed,
/// else the flat bed's elevation); `surface = depth + elevation`; `id` is the stable particle
/// id (as a float, exact up to 2⁵³).
pub fn frame_of<const D: usize>(state: &State<D>, rho_w: f64) -> Frame {
    let f = &state.fluid;
    let n = f.len();
    let mut frame = Frame::new(D, state.time);
    let names = ["x", "y"];
    for (c, name) in names.iter().enumerate().take(D) {
        frame.push(*name, f.x.iter().map(|p| p[c]).collect());
    }
    let vnames = ["u", "v"];
    for (c, name) in vnames.iter().enumerate().take(D) {
        frame.push(*name, f.v.iter().map(|p| p[c]).collect());
    }
    let depth: Vec<f64> = f.rho.iter().map(|r| r / rho_w).collect();
    let elevation: Vec<f64> = if state.bottom.is_some() && f.bed.len() == n {
        f.bed.clone()
    } else {
        vec![state.flat_elevation; n]
    };
    let surface: Vec<f64> = depth.iter().zip(&elevation).map(|(d, e)| d + e).collect();
    frame.push("depth", depth);
    frame.push("h", f.h.clone());
    frame.push("mass", f.mass.clone());
    frame.push("elevation", elevation);
    frame.push("surface", surface);
    frame.push("id", f.id.iter().map(|&i| i as f64).collect());
    frame
}
