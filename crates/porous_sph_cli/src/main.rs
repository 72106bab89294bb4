//! `porous-sph`: run, check and report scenes. All logic lives in the library.

use anyhow::Result;
use clap::{Parser, Subcommand};
use porous_sph_cli::run::{run, ExportChoice, Interrupted, RunOptions};
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

/// Exit status of a run stopped by SIGINT or SIGTERM (the shell's 128 + SIGINT).
const INTERRUPTED_EXIT_CODE: u8 = 130;

#[derive(Parser)]
#[command(
    name = "porous-sph",
    version,
    about = "Porous flow in particle-based fluid simulations (Lenaerts et al. 2008)"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run a scene (the embedded default scene when SCENE is omitted) and write DIR.
    Run {
        /// Scene file (RON).
        scene: Option<PathBuf>,
        /// Output folder.
        #[arg(long, default_value = "out")]
        out: PathBuf,
        /// Number of frames to simulate (default: the scene's duration × frame rate).
        #[arg(long)]
        frames: Option<u64>,
        /// Worker threads (default: all cores).
        #[arg(long)]
        threads: Option<usize>,
        /// Particle file format (default: the scene's).
        #[arg(long, value_enum)]
        export: Option<ExportChoice>,
        /// Replace another run's output in DIR (its frames/, previews/ and metrics.jsonl; other
        /// files stay). Without it such a folder is refused.
        #[arg(long)]
        overwrite: bool,
    },
    /// Validate a scene: counts, memory estimate and first Δt, or the errors.
    Check {
        /// Scene file (RON).
        scene: PathBuf,
    },
    /// Run the validation ladders and write docs/report.md (run from the repository root).
    Report,
}

/// A stop flag set by SIGINT and SIGTERM: the first asks the run to finish its frame and stop,
/// a second one exits at once (files being written stay under their temporary names).
fn stop_on_signals() -> Option<Arc<AtomicBool>> {
    let stop = Arc::new(AtomicBool::new(false));
    let flag = Arc::clone(&stop);
    let installed = ctrlc::set_handler(move || {
        if flag.swap(true, Ordering::SeqCst) {
            eprintln!("porous-sph: second interrupt, exiting now");
            std::process::exit(i32::from(INTERRUPTED_EXIT_CODE));
        }
        eprintln!(
            "porous-sph: interrupt: finishing the current frame (interrupt again to quit now)"
        );
    });
    match installed {
        Ok(()) => Some(stop),
        Err(e) => {
            eprintln!("porous-sph: warning: cannot catch SIGINT/SIGTERM ({e}); a kill stops the run without a closing metrics line");
            None
        }
    }
}

fn main() -> Result<ExitCode> {
    let cli = Cli::parse();
    match cli.command {
        Command::Run {
            scene,
            out,
            frames,
            threads,
            export,
            overwrite,
        } => {
            let result = run(&RunOptions {
                scene,
                out,
                frames,
                threads,
                export,
                quiet: false,
                overwrite,
                stop: stop_on_signals(),
            });
            match result {
                Ok(summary) => eprintln!("{summary}"),
                Err(e) if e.is::<Interrupted>() => {
                    eprintln!("porous-sph: {e}");
                    return Ok(ExitCode::from(INTERRUPTED_EXIT_CODE));
                }
                Err(e) => return Err(e),
            }
        }
        Command::Check { scene } => {
            let parsed = porous_sph_io::scene::load_scene(&scene)?;
            let dir = scene.parent().map(PathBuf::from).unwrap_or_default();
            print!("{}", porous_sph_cli::check::check_summary(&parsed, &dir)?);
        }
        Command::Report => {
            let md = porous_sph_cli::report::report(&std::env::current_dir()?)?;
            println!("{md}");
        }
    }
    Ok(ExitCode::SUCCESS)
}
