//! `porous-sph`: run, check and report scenes. All logic lives in the library.

use anyhow::Result;
use clap::{Parser, Subcommand};
use porous_sph_cli::run::{run, ExportChoice, RunOptions};
use std::path::PathBuf;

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
    },
    /// Validate a scene: counts, memory estimate and first Δt, or the errors.
    Check {
        /// Scene file (RON).
        scene: PathBuf,
    },
    /// Run the validation ladders and write docs/report.md (run from the repository root).
    Report,
}

fn main() -> Result<()> {
    let cli = Cli::parse();
    match cli.command {
        Command::Run {
            scene,
            out,
            frames,
            threads,
            export,
        } => {
            let summary = run(&RunOptions {
                scene,
                out,
                frames,
                threads,
                export,
                quiet: false,
            })?;
            eprintln!("{summary}");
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
    Ok(())
}
