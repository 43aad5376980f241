//! dsguard ground side: simulator and tools (see the sim and URDF issues).
