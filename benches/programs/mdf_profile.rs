//! One read of an MDF 4 file through `vestim::log::read_any`, as the MDF bench does, for
//! CPU times and instruction counts that do not drift with the host's load:
//!
//! ```text
//! scripts/mdf_fixtures.py bench /tmp/fx/bench.mf4
//! cargo build --release --no-default-features --example mdf_profile
//! /usr/bin/time -v target/release/examples/mdf_profile /tmp/fx/bench.mf4
//! valgrind --tool=callgrind target/release/examples/mdf_profile /tmp/fx/bench.mf4
//! ```

fn main() {
    let path = std::env::args_os()
        .nth(1)
        .expect("usage: mdf_profile FILE.mf4");
    let log = vestim::log::read_any(std::path::Path::new(&path), None).expect("a readable log");
    println!("{} samples x {} channels", log.len(), log.channels().len());
}
