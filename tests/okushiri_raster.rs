//! The Okushiri scene from the terrain raster (`jobs/okushiri-2d-raster.json`, the GeoTIFF
//! of `jobs/data/make_okushiri_rasters.py`) against the same scene from the bottom-particle
//! file (`jobs/okushiri-2d.json`): the same bottom particles (positions to 1e-15 m, the
//! same elevations, n, h_b and areas), the same water, and after a few steps the same
//! depths to rounding (the particles come in another order, so sums round differently).
//! The ESRI ASCII grid beside the GeoTIFF gives the same elevations bit for bit.

use crate::support;
use support::*;

fn sorted_bed(run: &spate_scene::Run<2>) -> Vec<[f64; 6]> {
    let b = run.state.bottom.as_ref().expect("bottom particles");
    let mut v: Vec<[f64; 6]> = (0..b.x.len())
        .map(|k| {
            [
                b.x[k][0],
                b.x[k][1],
                b.elevation[k],
                b.manning[k],
                b.h[k],
                b.area[k],
            ]
        })
        .collect();
    v.sort_by(|a, c| (a[0], a[1]).partial_cmp(&(c[0], c[1])).unwrap());
    v
}

#[test]
fn okushiri_from_the_raster_is_the_okushiri_of_the_bed_file() {
    let file = build2(&scene("okushiri-2d"));
    let raster_scene = scene("okushiri-2d-raster");
    let raster = build2(&raster_scene);
    let (a, b) = (sorted_bed(&file), sorted_bed(&raster));
    assert_eq!(a.len(), 95_892);
    assert_eq!(a.len(), b.len());
    let mut dx = 0.0_f64;
    for (p, q) in a.iter().zip(&b) {
        dx = dx.max((p[0] - q[0]).abs()).max((p[1] - q[1]).abs());
        assert_eq!(p[2], q[2], "elevation at ({}, {})", p[0], p[1]);
        assert_eq!(p[3], q[3]);
        assert!(
            (p[4] - q[4]).abs() < 1e-15 && (p[5] - q[5]).abs() < 1e-18,
            "{p:?} {q:?}"
        );
    }
    eprintln!(
        "bottom particles: {} each, positions differ by at most {dx:.1e} m",
        a.len()
    );
    assert!(dx < 1e-14);
    assert_eq!(file.state.fluid.len(), raster.state.fluid.len());
    // the ESRI ASCII grid holds the same bed
    let mut asc = raster_scene.clone();
    if let spate_scene::Bed::Raster { path, .. } = &mut asc.bed {
        *path = "data/okushiri-bed.asc".into();
    }
    let from_asc = build2(&asc);
    let c = sorted_bed(&from_asc);
    assert_eq!(c.len(), b.len());
    for (p, q) in c.iter().zip(&b) {
        // the same values; positions to rounding (the .asc gives the centre of the SW cell,
        // the .tif the NW corner)
        assert!(
            (p[0] - q[0]).abs() < 1e-14 && (p[1] - q[1]).abs() < 1e-14,
            "{p:?} {q:?}"
        );
        assert_eq!(&p[2..], &q[2..], "asc and tif bed at ({}, {})", p[0], p[1]);
    }
    // a few steps of each: the same depths to rounding
    let (mut f, mut r) = (file, raster);
    for _ in 0..5 {
        f.solver.step(&mut f.state).expect("file step");
        r.solver.step(&mut r.state).expect("raster step");
    }
    let n = f.state.fluid.len();
    assert_eq!(n, r.state.fluid.len());
    let mut worst = 0.0_f64;
    for i in 0..n {
        assert_eq!(f.state.fluid.id[i], r.state.fluid.id[i]);
        worst = worst.max((depth(&f, i) - depth(&r, i)).abs());
    }
    eprintln!(
        "after 5 steps (t = {} s): largest depth difference {worst:.2e} m",
        f.state.time
    );
    assert!(worst < 1e-9, "{worst}");
}
