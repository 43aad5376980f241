//! Robots the simulator can fly, by name.

use crate::dynamics::Multibody;

/// Names accepted by [`builtin`].
pub const BUILTIN_NAMES: [&str; 2] = ["planar3", "spatial6"];

/// The dynamics of a built-in robot (`planar3` or `spatial6`, see
/// `dsguard::robots`).
///
/// # Errors
/// An unknown name (the message lists the known ones), or a model error.
pub fn builtin(name: &str) -> Result<Multibody, String> {
    match name {
        "planar3" => dsguard::robots::planar3()
            .map(|m| Multibody::from_model(m.model()))
            .map_err(|e| format!("planar3: {e}")),
        "spatial6" => dsguard::robots::spatial6()
            .map(|m| Multibody::from_model(&m))
            .map_err(|e| format!("spatial6: {e}")),
        other => Err(format!(
            "unknown robot {other:?}; built-in robots: {}",
            BUILTIN_NAMES.join(", ")
        )),
    }
}
