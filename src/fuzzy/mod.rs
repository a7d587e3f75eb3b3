//! Fuzzy inference: Mamdani and Sugeno systems with weighted rules, and the importers for
//! MATLAB `.fis` and fuzzylite `.fll` files.
//!
//! Parse once into a flat, immutable `Fis`; evaluate every tick with caller-owned scratch.
//! Must not allocate during evaluation.
