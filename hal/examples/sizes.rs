//! The RAM the executive's parts take (`size_of`, the same on the host and
//! on `thumbv7em-none-eabihf` up to alignment padding), for the table in
//! docs/target.md.
//!
//! ```text
//! cargo run --release -p dsguard-hal --example sizes
//! ```

use core::mem::size_of;

use dsguard_hal::executive::arm::{PlanarArm, SpatialArm};
use dsguard_hal::executive::plan::Plan;
use dsguard_hal::executive::predict::Predictor;
use dsguard_hal::executive::replan::{JobStatus, ReplanInput, ReplanJob};
use dsguard_hal::executive::Executive;
use dsguard_hal::mock::MockHal;
use dsguard_hal::standin::{Flight, FlightHal};

fn main() {
    let rows = [
        (
            "Executive<6, SpatialArm>",
            size_of::<Executive<6, SpatialArm>>(),
        ),
        (
            "ReplanJob<6, SpatialArm>",
            size_of::<ReplanJob<6, SpatialArm>>(),
        ),
        (
            "Predictor<6, SpatialArm>",
            size_of::<Predictor<6, SpatialArm>>(),
        ),
        ("ReplanInput<6>", size_of::<ReplanInput<6>>()),
        ("JobStatus", size_of::<JobStatus>()),
        ("Plan", size_of::<Plan>()),
        ("SpatialArm", size_of::<SpatialArm>()),
        (
            "Executive<3, PlanarArm>",
            size_of::<Executive<3, PlanarArm>>(),
        ),
        ("MockHal<6> (64 queued states)", size_of::<MockHal<6>>()),
        ("standin::FlightHal", size_of::<FlightHal>()),
        ("standin::Flight", size_of::<Flight>()),
    ];
    for (name, bytes) in rows {
        println!("{name:32} {bytes:>7} B");
    }
}
