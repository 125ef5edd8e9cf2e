//! The one output layer of every command: what goes to standard output and standard error.
//!
//! As ripgrep does, a closed pipe (`vestim adapters | head -1`) is a normal way to stop
//! reading: the command exits quietly with status 0. Any other failure to write standard
//! output (a full device, `>/dev/full`) is a clear error with status 1. Messages on standard
//! error never stop a command: if they cannot be written (`2>/dev/full`) they are dropped.

use std::fmt;
use std::io::{self, Write};

/// Writes to standard output; a closed pipe ends the process quietly, another failure ends
/// it with an error message.
pub fn write_stdout(args: fmt::Arguments<'_>, newline: bool) {
    let stdout = io::stdout();
    let mut w = stdout.lock();
    let result = w
        .write_fmt(args)
        .and_then(|()| if newline { w.write_all(b"\n") } else { Ok(()) })
        .and_then(|()| w.flush());
    if let Err(e) = result {
        drop(w);
        exit_on_stdout_error(&e);
    }
}

/// Ends the process after a failed write to standard output.
pub fn exit_on_stdout_error(e: &io::Error) -> ! {
    if e.kind() == io::ErrorKind::BrokenPipe {
        std::process::exit(0);
    }
    write_stderr(format_args!(
        "error: cannot write to standard output: {e}{}",
        if e.kind() == io::ErrorKind::StorageFull || e.raw_os_error() == Some(28) {
            ". The device is full: free some space or redirect the output elsewhere"
        } else {
            ""
        }
    ));
    std::process::exit(1);
}

/// Writes a line to standard error, ignoring failures (there is nowhere else to report them).
pub fn write_stderr(args: fmt::Arguments<'_>) {
    let stderr = io::stderr();
    let mut w = stderr.lock();
    let _ = w.write_fmt(args).and_then(|()| w.write_all(b"\n"));
}

/// True when `e` (or one of its causes) is a closed pipe.
pub fn is_broken_pipe(e: &anyhow::Error) -> bool {
    e.chain().any(|c| {
        c.downcast_ref::<io::Error>()
            .is_some_and(|io| io.kind() == io::ErrorKind::BrokenPipe)
    })
}

/// `println!` through the output layer.
macro_rules! outln {
    () => { $crate::cli::output::write_stdout(format_args!(""), true) };
    ($($arg:tt)*) => { $crate::cli::output::write_stdout(format_args!($($arg)*), true) };
}

/// `print!` through the output layer.
macro_rules! out {
    ($($arg:tt)*) => { $crate::cli::output::write_stdout(format_args!($($arg)*), false) };
}

/// `eprintln!` through the output layer.
macro_rules! note {
    () => { $crate::cli::output::write_stderr(format_args!("")) };
    ($($arg:tt)*) => { $crate::cli::output::write_stderr(format_args!($($arg)*)) };
}

pub(crate) use {note, out, outln};
