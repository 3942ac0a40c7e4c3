//! `spate import swe-sphysics` on real files: a guide case converts and the written scene
//! loads; a garbled value, a case file cut short, a missing series file and an existing
//! output are clear errors with their exit codes, and nothing is written.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn spate(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_spate"))
        .args(args)
        .output()
        .expect("run spate")
}

fn guide_case(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../tests/data/swe-sphysics")
        .join(name)
}

fn listing(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

#[test]
fn converts_a_case_with_a_series_file_and_the_scene_loads() {
    let tmp = tempfile::tempdir().unwrap();
    let d = tmp.path();
    // Okushiri's case with a small bed in place of the 96k-row tsunami_bed
    std::fs::copy(guide_case("Case2_okushiri.txt"), d.join("Case2.txt")).unwrap();
    std::fs::copy(guide_case("tsunami_obc"), d.join("tsunami_obc")).unwrap();
    let mut bed = String::from("4\n");
    for (x, y) in [(0.0, 0.0), (5.448, 0.0), (0.0, 3.402), (5.448, 3.402)] {
        bed.push_str(&format!("{x} {y} 0.0 0.025 3.0 9.3\n"));
    }
    std::fs::write(d.join("tsunami_bed"), bed).unwrap();
    let case = d.join("Case2.txt");
    let out = d.join("okushiri.json");
    let o = spate(&[
        "import",
        "swe-sphysics",
        case.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let err = stderr(&o);
    assert!(
        err.contains("ends at 22.5 s, before the end time 22.51 s"),
        "{err}"
    );
    assert_eq!(
        listing(d),
        [
            "Case2.txt",
            "okushiri.bed.txt",
            "okushiri.json",
            "okushiri.obc1.txt",
            "tsunami_bed",
            "tsunami_obc"
        ]
    );
    let scene = spate_scene::Scene::from_path(&out).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(scene.name, "Case2");
    assert_eq!(scene.walls.len(), 3);
    // written again without --force: refused, nothing changed
    let before = std::fs::read(&out).unwrap();
    let o = spate(&[
        "import",
        "swe-sphysics",
        case.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(73), "{}", stderr(&o));
    assert!(stderr(&o).contains("pass --force"), "{}", stderr(&o));
    assert_eq!(std::fs::read(&out).unwrap(), before);
    let o = spate(&[
        "import",
        "swe-sphysics",
        case.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--force",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
}

#[test]
fn bad_case_files_exit_65_and_write_nothing() {
    let tmp = tempfile::tempdir().unwrap();
    let d = tmp.path();
    // the Thacker listing as the guide prints it (2.416.667)
    std::fs::copy(
        guide_case("garbled/Case1_thacker_as_printed.txt"),
        d.join("thacker.txt"),
    )
    .unwrap();
    // the wet dam break cut after its 30th line
    let text = std::fs::read_to_string(guide_case("Case1_wet_dam_break_1d.txt")).unwrap();
    let cut: String = text.lines().take(30).map(|l| format!("{l}\n")).collect();
    std::fs::write(d.join("short.txt"), cut).unwrap();
    // Okushiri without its series file
    std::fs::copy(guide_case("Case2_okushiri.txt"), d.join("okushiri.txt")).unwrap();
    let before = listing(d);
    for (file, needle) in [
        ("thacker.txt", "thacker.txt:39: `2.416.667` is not valid for the water surface elevation at the South-East corner of fluid block 1 (m): expected a real number"),
        ("short.txt", "short.txt: the file ends after line 30, but the next line should hold"),
        ("okushiri.txt", "okushiri.txt:35: cannot read `tsunami_obc` (an open-boundary series)"),
    ] {
        let p = d.join(file);
        let o = spate(&["import", "swe-sphysics", p.to_str().unwrap()]);
        assert_eq!(o.status.code(), Some(65), "{file}: {}", stderr(&o));
        assert!(stderr(&o).contains(needle), "{file}: {}", stderr(&o));
        assert_eq!(listing(d), before, "{file}: nothing written");
    }
}
