//! The `rotorscope` command line: parses the arguments and dispatches to [`cli`], which
//! holds one file per subcommand.

mod cli;

use clap::Parser;

fn main() {
    let args = cli::Cli::parse();
    args.prepare_environment();
    cli::interrupt::install();
    if let Err(e) = cli::run(args) {
        std::process::exit(cli::report_error(&e));
    }
}
