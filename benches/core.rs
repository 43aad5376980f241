//! Benchmarks of the core evaluation (filled in by the core issue).
fn main() {}
