//! One run of the simulator bench's 60 s closed-loop manoeuvre (the 100 m circle with the
//! speed rising), for instruction counts that do not drift with the host's load:
//!
//! ```text
//! cargo build --release --no-default-features --example sim_profile
//! valgrind --tool=callgrind target/release/examples/sim_profile
//! ```
//!
//! Divide the total by 60 000 for instructions per 1 ms step (path follower, speed
//! controller and 100 Hz logging included).

use vestim::sim::{simulate, Manoeuvre};
use vestim::vehicle::VehicleParams;

fn main() {
    let car = VehicleParams::e30_325i();
    let mut m = Manoeuvre::builtin("steady_circle").expect("built-in manoeuvre");
    m.duration = Some(60.0);
    let log = simulate(&car, &m, &mut |_| {}).expect("the bench manoeuvre runs");
    println!("{} samples", log.len());
}
