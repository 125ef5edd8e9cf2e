//! The `vestim` command line: a thin layer that parses arguments, calls the library and turns
//! its typed errors into messages. No maths lives here.

mod cli;

fn main() -> std::process::ExitCode {
    // Mesa's Vulkan loader prints "XDG_RUNTIME_DIR is invalid or not set" for every instance on
    // a headless machine, although compute never needs a display. Point it at the temp folder
    // before any thread exists, so the message does not drown vestim's own output.
    if std::env::var_os("XDG_RUNTIME_DIR").is_none() {
        std::env::set_var("XDG_RUNTIME_DIR", std::env::temp_dir());
    }
    cli::run()
}
