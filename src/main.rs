//! `dynaplan`: the command line. Argument groups are in `args`, the command tree in `cli`, and
//! the commands in `runs` (episodes and their outputs) and `tools` (assets, validation, speed).
//! `plugins` is the catalogue of extension plugins this binary offers through `--plugin`.

mod args;
mod cli;
mod plugins;
mod runs;
mod summaries;
mod tools;

use clap::Parser;
use cli::{Cli, Cmd};

#[global_allocator]
static GLOBAL: dynaplan::alloc::Counting = dynaplan::alloc::Counting;

fn main() {
    let cli = Cli::parse();
    let r = match cli.cmd {
        c @ (Cmd::Demo { .. }
        | Cmd::Run { .. }
        | Cmd::Synthesize { .. }
        | Cmd::Eval { .. }
        | Cmd::Train { .. }
        | Cmd::Serve { .. }
        | Cmd::Experiment { .. }
        | Cmd::Compare { .. }
        | Cmd::Replay { .. }
        | Cmd::Export { .. }
        | Cmd::Merge { .. }) => runs::dispatch(c),
        c => tools::dispatch(c),
    };
    if let Err(e) = r {
        eprintln!("error: {e:#}");
        std::process::exit(1);
    }
}
