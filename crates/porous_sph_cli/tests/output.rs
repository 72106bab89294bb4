//! The output folder of `porous-sph run`: refused when it holds another run's output unless
//! `--overwrite`, no temporary file left, a manifest and scene copy, a closing metrics line on a
//! stop request, I/O errors that name the path, plain progress lines on a pipe, and SIGINT /
//! SIGTERM on the real binary.

use porous_sph_cli::run::{
    preview_bounds, run, ExportChoice, Interrupted, Manifest, RunOptions, MANIFEST_FILE,
    SCENE_COPY_FILE,
};
use porous_sph_io::output::{read_run, RunStatus, TMP_SUFFIX};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::atomic::AtomicBool;
use std::sync::Arc;
use std::time::{Duration, Instant, SystemTime};

/// A 64-particle block in a 2-layer tank (a few hundred particles): frames take milliseconds.
const TINY_SCENE: &str = r#"(
    version: 1,
    name: "tiny_tank",
    duration: 0.04,
    frame_rate: 50,
    spacing: 0.01,
    fluid_blocks: [(shape: Box(min: (0.01, 0.01, 0.01), max: (0.05, 0.05, 0.05)))],
    boundaries: [(shape: Container(min: (0, 0, 0), max: (0.06, 0.06, 0.08)), layers: 2)],
)
"#;

/// Longest wait for the child process in the signal tests.
const CHILD_TIMEOUT: Duration = Duration::from_secs(120);

fn tiny_scene(dir: &Path) -> PathBuf {
    let path = dir.join("tiny.ron");
    std::fs::write(&path, TINY_SCENE).expect("write scene");
    path
}

fn options(scene: &Path, out: &Path, frames: u64) -> RunOptions {
    RunOptions {
        scene: Some(scene.to_path_buf()),
        out: out.to_path_buf(),
        frames: Some(frames),
        threads: Some(1),
        export: Some(ExportChoice::Ply),
        quiet: true,
        ..RunOptions::default()
    }
}

fn names_in(dir: &Path) -> Vec<String> {
    let mut names: Vec<String> = std::fs::read_dir(dir)
        .expect("read dir")
        .map(|e| e.expect("entry").file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    names
}

/// Every file below `dir`, recursively.
fn all_files(dir: &Path) -> Vec<PathBuf> {
    let mut files = Vec::new();
    for entry in std::fs::read_dir(dir).expect("read dir") {
        let path = entry.expect("entry").path();
        if path.is_dir() {
            files.extend(all_files(&path));
        } else {
            files.push(path);
        }
    }
    files
}

fn assert_no_tmp_files(out: &Path) {
    let tmp: Vec<_> = all_files(out)
        .into_iter()
        .filter(|p| p.to_string_lossy().ends_with(TMP_SUFFIX))
        .collect();
    assert!(tmp.is_empty(), "temporary files left: {tmp:?}");
}

#[test]
fn another_runs_output_is_refused_and_overwrite_clears_only_it() {
    let dir = tempfile::tempdir().expect("temp dir");
    let scene = tiny_scene(dir.path());
    let out = dir.path().join("out");
    run(&options(&scene, &out, 3)).expect("first run");
    assert_eq!(names_in(&out.join("frames")).len(), 4);
    std::fs::write(out.join("notes.txt"), "mine").expect("user file");
    std::fs::write(out.join("frames").join("README"), "mine too").expect("user file");

    let err = run(&options(&scene, &out, 1)).expect_err("stale frames must be refused");
    let message = format!("{err:#}");
    assert!(message.contains(&out.display().to_string()), "{message}");
    assert!(message.contains("--overwrite"), "{message}");
    assert!(message.contains("frames"), "{message}");
    assert_eq!(
        names_in(&out.join("frames")).len(),
        5,
        "refusal touched frames"
    );

    run(&RunOptions {
        overwrite: true,
        ..options(&scene, &out, 1)
    })
    .expect("overwrite run");
    assert_eq!(
        names_in(&out.join("frames")),
        ["README", "frame_00000.ply", "frame_00001.ply"]
    );
    assert_eq!(
        names_in(&out.join("previews")),
        ["frame_00000.png", "frame_00001.png"]
    );
    let (frames, end) = read_run(&out.join("metrics.jsonl")).expect("metrics");
    assert_eq!(frames.iter().map(|m| m.frame).collect::<Vec<_>>(), [0, 1]);
    assert_eq!(end.expect("closing line").end, RunStatus::Completed);
    assert_eq!(
        std::fs::read_to_string(out.join("notes.txt")).expect("kept"),
        "mine"
    );
}

#[test]
fn metrics_file_alone_is_another_runs_output() {
    let dir = tempfile::tempdir().expect("temp dir");
    let scene = tiny_scene(dir.path());
    let out = dir.path().join("out");
    std::fs::create_dir_all(&out).expect("out");
    std::fs::write(out.join("metrics.jsonl"), "").expect("metrics");
    let message = format!("{:#}", run(&options(&scene, &out, 1)).expect_err("refused"));
    assert!(message.contains("metrics.jsonl"), "{message}");
}

#[test]
fn a_run_leaves_no_temporary_file_a_manifest_and_a_scene_copy() {
    let dir = tempfile::tempdir().expect("temp dir");
    let scene = tiny_scene(dir.path());
    let out = dir.path().join("out");
    run(&RunOptions {
        export: Some(ExportChoice::Vtk),
        ..options(&scene, &out, 2)
    })
    .expect("run");
    assert_no_tmp_files(&out);
    assert_eq!(
        names_in(&out),
        [
            "frames",
            "manifest.json",
            "metrics.jsonl",
            "previews",
            "scene.ron"
        ]
    );
    assert_eq!(names_in(&out.join("frames")).len(), 3);

    let text = std::fs::read_to_string(out.join(MANIFEST_FILE)).expect("manifest");
    let manifest: Manifest = serde_json::from_str(&text).expect("manifest json");
    assert_eq!(manifest.version, env!("CARGO_PKG_VERSION"));
    assert!(!manifest.command_line.is_empty());
    assert_eq!(manifest.scene, scene.display().to_string());
    assert_eq!(manifest.scene_name, "tiny_tank");
    assert_eq!(manifest.scene_copy, SCENE_COPY_FILE);
    assert_eq!(manifest.spacing, 0.01);
    assert_eq!(manifest.threads, 1);
    assert_eq!(manifest.frames, 2);
    assert_eq!(manifest.export, "vtk");
    let now = SystemTime::now()
        .duration_since(SystemTime::UNIX_EPOCH)
        .expect("clock")
        .as_secs();
    assert!(
        manifest.started_unix_s <= now && now - manifest.started_unix_s < 3600,
        "start {} vs now {now}",
        manifest.started_unix_s
    );
    assert_eq!(
        std::fs::read(out.join(SCENE_COPY_FILE)).expect("copy"),
        TINY_SCENE.as_bytes()
    );
}

#[test]
fn a_stop_request_finishes_the_frame_writes_a_closing_line_and_errors() {
    let dir = tempfile::tempdir().expect("temp dir");
    let scene = tiny_scene(dir.path());
    let out = dir.path().join("out");
    let err = run(&RunOptions {
        stop: Some(Arc::new(AtomicBool::new(true))),
        ..options(&scene, &out, 5)
    })
    .expect_err("a stop request is an error");
    let interrupted = err.downcast_ref::<Interrupted>().expect("Interrupted");
    assert_eq!(interrupted.last_frame, 0);
    assert!(
        err.to_string().contains("interrupted after frame 0"),
        "{err}"
    );
    let (frames, end) = read_run(&out.join("metrics.jsonl")).expect("metrics");
    assert_eq!(frames.len(), 1);
    let end = end.expect("closing line");
    assert_eq!(end.end, RunStatus::Interrupted);
    assert_eq!(end.last_frame, Some(0));
    assert_eq!(names_in(&out.join("frames")), ["frame_00000.ply"]);
    assert_no_tmp_files(&out);
}

#[test]
fn io_errors_name_the_path_and_what_was_being_done() {
    let dir = tempfile::tempdir().expect("temp dir");
    let scene = tiny_scene(dir.path());
    let out = dir.path().join("out");
    std::fs::create_dir_all(&out).expect("out");
    let frames = out.join("frames");
    std::fs::write(&frames, "a file where the frames folder goes").expect("file");
    let message = format!(
        "{:#}",
        run(&options(&scene, &out, 1)).expect_err("must fail")
    );
    assert!(message.contains(&frames.display().to_string()), "{message}");
    assert!(message.contains("creating the frames folder"), "{message}");

    let not_a_folder = dir.path().join("plain_file");
    std::fs::write(&not_a_folder, "x").expect("file");
    let message = format!(
        "{:#}",
        run(&options(&scene, &not_a_folder, 1)).expect_err("must fail")
    );
    assert!(
        message.contains(&not_a_folder.display().to_string()),
        "{message}"
    );
}

#[test]
fn previews_frame_the_walls_and_domain_not_the_particles() {
    let dir = tempfile::tempdir().expect("temp dir");
    let path = tiny_scene(dir.path());
    let scene = porous_sph_io::scene::load_scene(&path).expect("scene");
    let build = porous_sph_io::spawn::build_scene(&scene, dir.path()).expect("build");
    let (lo, hi) = preview_bounds(&scene, &build).expect("bounds");
    // The container (0..0.06, 0..0.06, 0..0.08, open top, its side walls ending within a
    // spacing of the top) with its 2 wall layers (1 cm apart) outside it, plus the 5 % margin:
    // within 0.03 m of the container on every side.
    let (box_lo, box_hi) = ([0.0f32, 0.0, 0.0], [0.06f32, 0.06, 0.08 - 0.01]);
    for axis in 0..3 {
        assert!(
            lo[axis] <= box_lo[axis] && lo[axis] > box_lo[axis] - 0.03,
            "{lo:?}"
        );
        assert!(
            hi[axis] >= box_hi[axis] && hi[axis] < box_hi[axis] + 0.03,
            "{hi:?}"
        );
    }

    // Without walls or domain: the fluid's initial extent.
    let open = TINY_SCENE.replace(
        "boundaries: [(shape: Container(min: (0, 0, 0), max: (0.06, 0.06, 0.08)), layers: 2)],",
        "",
    );
    let scene = porous_sph_io::scene::parse_scene(&open, Path::new("open.ron")).expect("scene");
    let build = porous_sph_io::spawn::build_scene(&scene, dir.path()).expect("build");
    let (lo, hi) = preview_bounds(&scene, &build).expect("bounds");
    for axis in 0..3 {
        assert!(lo[axis] > 0.0 && hi[axis] < 0.06, "{lo:?} {hi:?}");
    }

    // With a domain: the walls and the domain together.
    let with_domain = TINY_SCENE.replace(
        "    fluid_blocks",
        "    domain: (min: (-0.5, -0.1, -1.0), max: (0.1, 0.1, 0.1)),\n    fluid_blocks",
    );
    let scene =
        porous_sph_io::scene::parse_scene(&with_domain, Path::new("domain.ron")).expect("scene");
    let build = porous_sph_io::spawn::build_scene(&scene, dir.path()).expect("build");
    let (lo, hi) = preview_bounds(&scene, &build).expect("bounds");
    assert!(lo[0] < -0.5 && lo[2] < -1.0 && hi[2] > 0.1, "{lo:?} {hi:?}");
}

/// Waits for `child` to exit, at most [`CHILD_TIMEOUT`] (then kills it and fails).
fn wait_for(child: &mut std::process::Child) -> std::process::Output {
    let start = Instant::now();
    while child.try_wait().expect("try_wait").is_none() {
        if start.elapsed() > CHILD_TIMEOUT {
            let _ = child.kill();
            panic!("porous-sph did not exit within {CHILD_TIMEOUT:?}");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    let mut stderr = String::new();
    if let Some(mut e) = child.stderr.take() {
        use std::io::Read;
        e.read_to_string(&mut stderr).expect("stderr");
    }
    std::process::Output {
        status: child.wait().expect("wait"),
        stdout: Vec::new(),
        stderr: stderr.into_bytes(),
    }
}

#[test]
fn piped_stderr_gets_plain_progress_lines() {
    let dir = tempfile::tempdir().expect("temp dir");
    let scene = tiny_scene(dir.path());
    let out = dir.path().join("out");
    let mut child = Command::new(env!("CARGO_BIN_EXE_porous-sph"))
        .arg("run")
        .arg(&scene)
        .arg("--out")
        .arg(&out)
        .args(["--frames", "2", "--threads", "1"])
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn porous-sph");
    let output = wait_for(&mut child);
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(output.status.success(), "{stderr}");
    // The first frame and the last always print; frames in between at most every 5 s.
    let first = stderr.lines().find(|l| l.starts_with("frame 0/2 "));
    assert!(
        first.is_some_and(|l| l.contains("substeps") && l.contains("ETA")),
        "{stderr}"
    );
    let last = stderr.lines().find(|l| l.starts_with("frame 2/2 "));
    assert!(last.is_some_and(|l| l.contains("t = 0.040 s")), "{stderr}");
}

#[test]
fn sigint_and_sigterm_finish_the_frame_and_exit_non_zero() {
    let Ok(kill) = which_kill() else {
        eprintln!("no `kill` command: signal test skipped");
        return;
    };
    for signal in ["INT", "TERM"] {
        let dir = tempfile::tempdir().expect("temp dir");
        let scene = tiny_scene(dir.path());
        let out = dir.path().join("out");
        let mut child = Command::new(env!("CARGO_BIN_EXE_porous-sph"))
            .arg("run")
            .arg(&scene)
            .arg("--out")
            .arg(&out)
            .args(["--frames", "1000000", "--threads", "1"])
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .expect("spawn porous-sph");
        // Two metrics lines: the handler is installed and frames are being written.
        let metrics = out.join("metrics.jsonl");
        let start = Instant::now();
        while std::fs::read_to_string(&metrics).map_or(0, |t| t.lines().count()) < 2 {
            assert!(
                start.elapsed() < CHILD_TIMEOUT,
                "no frames after {CHILD_TIMEOUT:?}"
            );
            std::thread::sleep(Duration::from_millis(20));
        }
        let sent = Command::new(&kill)
            .arg(format!("-{signal}"))
            .arg(child.id().to_string())
            .status()
            .expect("kill");
        assert!(sent.success());
        let output = wait_for(&mut child);
        let stderr = String::from_utf8_lossy(&output.stderr);
        assert_eq!(output.status.code(), Some(130), "SIG{signal}: {stderr}");
        assert!(stderr.contains("interrupted after frame"), "{stderr}");
        let (frames, end) = read_run(&metrics).expect("metrics");
        let end = end.expect("closing line");
        assert_eq!(end.end, RunStatus::Interrupted, "SIG{signal}");
        assert_eq!(end.last_frame, frames.last().map(|m| m.frame));
        assert_no_tmp_files(&out);
        assert_eq!(names_in(&out.join("frames")).len(), frames.len());
    }
}

#[test]
fn sigkill_leaves_only_complete_frames_and_whole_metrics_lines() {
    let Ok(kill) = which_kill() else {
        eprintln!("no `kill` command: signal test skipped");
        return;
    };
    let dir = tempfile::tempdir().expect("temp dir");
    let scene = tiny_scene(dir.path());
    let out = dir.path().join("out");
    let mut child = Command::new(env!("CARGO_BIN_EXE_porous-sph"))
        .arg("run")
        .arg(&scene)
        .arg("--out")
        .arg(&out)
        .args(["--frames", "1000000", "--threads", "1"])
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .expect("spawn porous-sph");
    let metrics = out.join("metrics.jsonl");
    let start = Instant::now();
    while std::fs::read_to_string(&metrics).map_or(0, |t| t.lines().count()) < 5 {
        assert!(
            start.elapsed() < CHILD_TIMEOUT,
            "no frames after {CHILD_TIMEOUT:?}"
        );
        std::thread::sleep(Duration::from_millis(5));
    }
    let sent = Command::new(&kill)
        .arg("-KILL")
        .arg(child.id().to_string())
        .status()
        .expect("kill");
    assert!(sent.success());
    let status = wait_for(&mut child).status;
    assert!(!status.success());
    // No closing line (killed), every complete line reads back, and every frame file that has
    // its final name is a whole PLY (at most the frame being written is left as a .tmp).
    let (frames, end) = read_run(&metrics).expect("metrics");
    assert!(end.is_none() && frames.len() >= 5);
    let mut tmp = 0;
    for path in all_files(&out.join("frames")) {
        if path.to_string_lossy().ends_with(TMP_SUFFIX) {
            tmp += 1;
        } else {
            porous_sph_io::output::read_ply(&path).expect("a complete frame");
        }
    }
    assert!(tmp <= 1, "{tmp} temporary frames");
}

fn which_kill() -> Result<PathBuf, ()> {
    ["/usr/bin/kill", "/bin/kill"]
        .into_iter()
        .map(PathBuf::from)
        .find(|p| p.exists())
        .ok_or(())
}
