//! Gauge CSV: layout, round trip, resume by rows and by time.

use spate_output::{read_gauges, Gauge, GaugeResume, GaugeSample, GaugeWriter, OutputError};
use std::fs;

fn gauges() -> Vec<Gauge> {
    vec![
        Gauge {
            name: "G1".into(),
            x: 1.5,
            y: 0.0,
        },
        Gauge {
            name: "bend".into(),
            x: 3.0,
            y: -0.25,
        },
    ]
}

fn sample(t: f64, g: usize) -> GaugeSample {
    GaugeSample {
        depth: 0.1 * t + g as f64,
        surface: 0.3 + 0.1 * t,
        u: -t,
        v: 1e-310,
    }
}

fn write_rows(w: &mut GaugeWriter, from: usize, to: usize) {
    for k in from..to {
        let t = k as f64 * 0.1;
        w.write(t, &[sample(t, 0), sample(t, 1)]).unwrap();
    }
}

#[test]
fn layout_and_round_trip() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("gauges.csv");
    let mut w = GaugeWriter::open(&p, &gauges(), GaugeResume::Fresh).unwrap();
    write_rows(&mut w, 0, 3);
    w.sync().unwrap();
    let text = fs::read_to_string(&p).unwrap();
    let first = text.lines().next().unwrap();
    assert_eq!(
        first,
        "time,G1_depth,G1_surface,G1_u,G1_v,bend_depth,bend_surface,bend_u,bend_v"
    );
    assert_eq!(
        text.lines().nth(1).unwrap(),
        "0.0,0.0,0.3,-0.0,1e-310,1.0,0.3,-0.0,1e-310"
    );
    assert_eq!(
        fs::read_to_string(dir.path().join("gauges_positions.csv")).unwrap(),
        "name,x,y\nG1,1.5,0.0\nbend,3.0,-0.25\n"
    );
    let s = read_gauges(&p).unwrap();
    assert_eq!(s.names, vec!["G1", "bend"]);
    assert_eq!(s.times.len(), 3);
    for (k, &t) in s.times.iter().enumerate() {
        assert_eq!(t, k as f64 * 0.1);
        assert_eq!(s.samples[k][1], sample(t, 1));
    }
    assert_eq!(s.series(0, |g| g.depth).len(), 3);
}

#[test]
fn resume_by_rows_and_by_time() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("g.csv");
    {
        let mut w = GaugeWriter::open(&p, &gauges(), GaugeResume::Fresh).unwrap();
        write_rows(&mut w, 0, 8);
    } // crash after 8 rows; checkpoint was at 5 rows
    let mut w = GaugeWriter::open(&p, &gauges(), GaugeResume::Rows(5)).unwrap();
    assert_eq!(w.rows(), 5);
    write_rows(&mut w, 5, 10);
    drop(w);
    let s = read_gauges(&p).unwrap();
    let want: Vec<f64> = (0..10).map(|k| k as f64 * 0.1).collect();
    assert_eq!(s.times, want);

    // By time: keep t <= 0.45 (rows 0..=4), continue.
    let mut w = GaugeWriter::open(&p, &gauges(), GaugeResume::UpToTime(0.45)).unwrap();
    assert_eq!(w.rows(), 5);
    assert!(
        w.write(0.4, &[sample(0.4, 0), sample(0.4, 1)]).is_err(),
        "time going back refused"
    );
    write_rows(&mut w, 5, 7);
    drop(w);
    assert_eq!(read_gauges(&p).unwrap().times.len(), 7);

    let err = GaugeWriter::open(&p, &gauges(), GaugeResume::Rows(50)).unwrap_err();
    assert!(
        matches!(err, OutputError::Missing { found: 7, .. }),
        "{err}"
    );
    let other = vec![Gauge {
        name: "X".into(),
        x: 0.0,
        y: 0.0,
    }];
    let err = GaugeWriter::open(&p, &other, GaugeResume::Rows(1)).unwrap_err();
    assert!(err.to_string().contains("does not match"), "{err}");
}

#[test]
fn wrong_sample_count_is_an_error() {
    let dir = tempfile::tempdir().unwrap();
    let mut w = GaugeWriter::open(dir.path().join("g.csv"), &gauges(), GaugeResume::Fresh).unwrap();
    assert!(w.write(0.0, &[sample(0.0, 0)]).is_err());
    let dup = vec![gauges()[0].clone(), gauges()[0].clone()];
    assert!(GaugeWriter::open(dir.path().join("h.csv"), &dup, GaugeResume::Fresh).is_err());
}
