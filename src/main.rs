//! The `vestim` command line: a thin layer that parses arguments, calls the library and turns
//! its typed errors into messages. No maths lives here.

mod cli;

fn main() -> std::process::ExitCode {
    cli::run()
}
