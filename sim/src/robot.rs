//! Robots the simulator can fly: built-in names or URDF files.

use std::path::Path;

use crate::dynamics::Multibody;
use dsguard_files::urdf::{self, LoadOptions, LoadedRobot, ModelVisitor};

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

/// The dynamics of `spec`: a built-in name ([`BUILTIN_NAMES`]) or the path of
/// a URDF file (planar 3-joint or spatial 6-joint, see [`dsguard_files::urdf`]).
///
/// # Errors
/// An unknown name that is not an existing file, or the URDF loader's error
/// with the path.
pub fn resolve(spec: &str) -> Result<Multibody, String> {
    if BUILTIN_NAMES.contains(&spec) {
        return builtin(spec);
    }
    let path = Path::new(spec);
    if !path.exists() {
        return Err(format!(
            "unknown robot {spec:?}: not a built-in robot ({}) and no such file",
            BUILTIN_NAMES.join(", ")
        ));
    }
    let loaded = urdf::load_file(path, &LoadOptions::default())
        .map_err(|e| format!("{}: {e}", path.display()))?;
    Ok(multibody_of(&loaded))
}

/// The dynamics of a loaded robot file, any supported size (a planar arm
/// is simulated as the spatial chain it is).
pub fn multibody_of(loaded: &LoadedRobot) -> Multibody {
    struct ToMultibody;
    impl ModelVisitor for ToMultibody {
        type Output = Multibody;
        fn planar<const N: usize>(
            self,
            model: &dsguard::PlanarModel<N>,
            _task: dsguard::Task,
        ) -> Multibody {
            Multibody::from_model(model.model())
        }
        fn spatial<const N: usize>(
            self,
            model: &dsguard::RobotModel<N>,
            _task: dsguard::Task,
        ) -> Multibody {
            Multibody::from_model(model)
        }
    }
    loaded.visit(ToMultibody)
}
