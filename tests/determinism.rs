//! Determinism: the CLI's metrics and particle files are bit-identical for 1 and 2 threads.

use porous_sph_cli::run::{run, ExportChoice, RunOptions};
use std::path::Path;

fn strip_timing(line: &str) -> String {
    let mut v: serde_json::Value = serde_json::from_str(line).expect("json line");
    if let Some(o) = v.as_object_mut() {
        o.remove("wall_s");
        o.remove("stage_ms");
    }
    v.to_string()
}

#[test]
fn metrics_and_ply_frames_are_bit_identical_for_one_and_two_threads() {
    let dir = tempfile::tempdir().expect("temp dir");
    let scene = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("assets/scenes/validation/t8_pour_fixed_cube.ron");
    let mut outs = Vec::new();
    for threads in [1usize, 2] {
        let out = dir.path().join(format!("t{threads}"));
        run(&RunOptions {
            scene: Some(scene.clone()),
            out: out.clone(),
            frames: Some(3),
            threads: Some(threads),
            export: Some(ExportChoice::Ply),
            quiet: true,
            ..RunOptions::default()
        })
        .expect("run");
        outs.push(out);
    }
    let metrics: Vec<Vec<String>> = outs
        .iter()
        .map(|o| {
            std::fs::read_to_string(o.join("metrics.jsonl"))
                .expect("metrics")
                .lines()
                .map(strip_timing)
                .collect()
        })
        .collect();
    assert_eq!(
        metrics[0], metrics[1],
        "metrics differ between 1 and 2 threads"
    );
    for f in 0..=3 {
        let name = format!("frames/frame_{f:05}.ply");
        let a = std::fs::read(outs[0].join(&name)).expect("ply");
        let b = std::fs::read(outs[1].join(&name)).expect("ply");
        assert!(a == b, "{name} differs between 1 and 2 threads");
    }
}
