//! The iceoryx2 services that carry [`crate::msg`], built in one place so that
//! both processes ask for the same QoS (an opener asking for more than the
//! creator fixed fails with an incompatible-QoS error).
//!
//! Names are `dsguard/<prefix>/<stream>`; the prefix separates runs (parallel
//! tests use a unique one).
//!
//! Beside the four sample streams, two **wake-up** event services let a
//! waiting process sleep in the kernel until its peer has published, instead
//! of polling: the simulator notifies `state-ready` after each state it
//! publishes, the flight notifies `cmd-ready` after each command. A
//! notification only says "look now"; the samples themselves are always
//! read from the streams, so a lost or spurious wake-up costs at most a
//! timeout, never data.

use iceoryx2::prelude::*;
use iceoryx2::service::port_factory::event::PortFactory as EventFactory;
use iceoryx2::service::port_factory::publish_subscribe::PortFactory;

use crate::msg::{Event, JointRateCmd, Telemetry, VehicleState};

/// The state stream's port factory.
pub type StateFactory = PortFactory<ipc::Service, VehicleState, ()>;

/// Error type of service creation.
pub type Error = Box<dyn std::error::Error + Send + Sync>;

/// The four streams of one run.
#[derive(Debug, Clone)]
pub struct ServiceNames {
    /// Vehicle state, sim → flight.
    pub state: ServiceName,
    /// Joint-rate commands, flight → sim.
    pub cmd: ServiceName,
    /// Events, both directions.
    pub event: ServiceName,
    /// Flight telemetry.
    pub telemetry: ServiceName,
    /// Wake-up: a vehicle state was published (sim notifies, flight listens).
    pub state_ready: ServiceName,
    /// Wake-up: a command was published (flight notifies, sim listens).
    pub cmd_ready: ServiceName,
}

impl ServiceNames {
    /// Names for run `prefix` (non-empty, short: it is part of file names).
    ///
    /// # Errors
    /// An empty prefix, or one that makes an invalid service name (too
    /// long, for one).
    pub fn new(prefix: &str) -> Result<Self, Error> {
        if prefix.is_empty() {
            return Err("the prefix is empty".into());
        }
        let mk = |s: &str| {
            ServiceName::new(&format!("dsguard/{prefix}/{s}"))
                .map_err(|e| -> Error { format!("{e:?}").into() })
        };
        Ok(ServiceNames {
            state: mk("state")?,
            cmd: mk("cmd")?,
            event: mk("event")?,
            telemetry: mk("telemetry")?,
            state_ready: mk("state-ready")?,
            cmd_ready: mk("cmd-ready")?,
        })
    }
}

/// The names of run `prefix` given on a command line as `--prefix`, or
/// the message for the user: what is wrong with the argument and what the
/// prefix is for. Both processes check their argument with it before they
/// start anything.
///
/// # Errors
/// The message, when [`ServiceNames::new`] refuses the prefix.
pub fn names_from_argument(prefix: &str) -> Result<ServiceNames, String> {
    ServiceNames::new(prefix).map_err(|e| {
        format!(
            "--prefix ({} characters) does not make valid service names \
             dsguard/<prefix>/state-ready, ...: {e}",
            prefix.chars().count()
        )
    })
}

/// Publishers of the streams that have exactly one sender (state: the
/// simulator; commands and telemetry: the flight process). A second process
/// in the same role is refused when it creates its publisher
/// (`ExceedsMaxSupportedPublishers`, see [`is_role_taken`]) and takes no
/// port of the others: the flight creates its command publisher first.
pub const SINGLE_PUBLISHER: usize = 1;

/// Publishers of the event stream: the simulator, the flight process, a
/// ground process, and one spare (a refused duplicate never gets this far).
pub const EVENT_PUBLISHERS: usize = 4;

/// Subscribers of each stream (the state stream: the flight and a monitor
/// of the run; events: flight, ground and monitors).
pub const MAX_SUBSCRIBERS: usize = 4;

/// Whether a port-creation error (as text) says that the stream already has
/// its publisher: another process holds this role on the prefix.
pub fn is_role_taken(err: &str) -> bool {
    err.contains("ExceedsMaxSupportedPublishers")
}

/// QoS shared by every stream: latest-value semantics (safe overflow, so a
/// slow or dead subscriber never blocks the sender), a small history for late
/// joiners; `publishers` senders at most.
fn open<T: core::fmt::Debug + ZeroCopySend + 'static>(
    node: &Node<ipc::Service>,
    name: &ServiceName,
    buffer: usize,
    publishers: usize,
) -> Result<PortFactory<ipc::Service, T, ()>, Error> {
    node.service_builder(name)
        .publish_subscribe::<T>()
        .max_publishers(publishers)
        .max_subscribers(MAX_SUBSCRIBERS)
        .max_nodes(8)
        .history_size(1)
        .subscriber_max_buffer_size(buffer)
        .subscriber_max_borrowed_samples(2)
        .enable_safe_overflow(true)
        .open_or_create()
        .map_err(|e| -> Error { format!("service {name}: {e:?}").into() })
}

/// Vehicle-state stream (buffer 8: the flight side sees reordering and gaps;
/// one publisher: the simulator).
pub fn state(node: &Node<ipc::Service>, n: &ServiceNames) -> Result<StateFactory, Error> {
    open(node, &n.state, 8, SINGLE_PUBLISHER)
}
/// Joint-rate command stream (one publisher: the flight process that
/// commands the vehicle).
pub fn cmd(
    node: &Node<ipc::Service>,
    n: &ServiceNames,
) -> Result<PortFactory<ipc::Service, JointRateCmd, ()>, Error> {
    open(node, &n.cmd, 8, SINGLE_PUBLISHER)
}
/// Event stream (buffer 64: events must not be lost).
pub fn event(
    node: &Node<ipc::Service>,
    n: &ServiceNames,
) -> Result<PortFactory<ipc::Service, Event, ()>, Error> {
    open(node, &n.event, 64, EVENT_PUBLISHERS)
}
/// Telemetry stream (buffer 4096: a ground reader polls it in bursts, and a
/// lockstep run ticks several thousand times a second, so a ground process
/// descheduled for a few hundred ms must not lose records; one publisher:
/// the flight process).
pub fn telemetry(
    node: &Node<ipc::Service>,
    n: &ServiceNames,
) -> Result<PortFactory<ipc::Service, Telemetry, ()>, Error> {
    open(node, &n.telemetry, 4096, SINGLE_PUBLISHER)
}

/// A wake-up event service (no deadline: liveness is judged on the sample
/// streams, where a silent peer is told apart from a dead one).
fn wakeup(
    node: &Node<ipc::Service>,
    name: &ServiceName,
) -> Result<EventFactory<ipc::Service>, Error> {
    node.service_builder(name)
        .event()
        .max_notifiers(2)
        .max_listeners(2)
        .max_nodes(8)
        .event_id_max_value(1)
        .open_or_create()
        .map_err(|e| -> Error { format!("service {name}: {e:?}").into() })
}

/// Wake-up after a vehicle state.
pub fn state_ready(
    node: &Node<ipc::Service>,
    n: &ServiceNames,
) -> Result<EventFactory<ipc::Service>, Error> {
    wakeup(node, &n.state_ready)
}

/// Wake-up after a joint-rate command.
pub fn cmd_ready(
    node: &Node<ipc::Service>,
    n: &ServiceNames,
) -> Result<EventFactory<ipc::Service>, Error> {
    wakeup(node, &n.cmd_ready)
}
