//! Fuzzy inference: Mamdani and Sugeno systems with weighted rules, the importers for MATLAB
//! `.fis`, fuzzylite `.fll` and an inline TOML form, and the export to MATLAB `.fis`.
//!
//! Build (or parse) once into a flat, immutable [`Fis`]; evaluate every tick with caller-owned
//! scratch: `fis.eval(&inputs, &mut outputs, &mut scratch)`. Evaluation must not allocate,
//! lock, log or panic (architecture.md §1); everything else here runs at start-up or offline.
//!
//! Conventions (models.md §4): inputs are clamped to their universe; rule firing is
//! `w_r * T(mu...)`; rules with `w_r < 0.05` are pruned (skipped and counted); Mamdani outputs
//! are defuzzified on a fixed grid (201 points by default, for determinism); when no rule
//! fires an output takes its configured fallback and [`EvalStatus`] flags it.
//!
//! Files: `mf` (shapes), `ops` (operators, grid), `defuzz`, `system` (the `Fis` and its
//! description types), `builder`, `eval`, `matlab` (`.fis` in and out), `fll`, `spec` (TOML),
//! `load` (by path), `surface` (sampling and plotting), `text` (shared lexing), `error`.

mod builder;
mod defuzz;
mod error;
mod eval;
mod fll;
mod load;
mod matlab;
mod mf;
mod ops;
pub mod spec;
mod surface;
mod system;
mod text;

pub use builder::{FisBuilder, InputId, OutputId, triangular_partition};
pub use error::{
    BuildSite, FisBuildError, FisBuildErrorKind, FisEvalError, FisLoadError, FisParseError,
    FisParseErrorKind,
};
pub use eval::{EvalStatus, FisScratch};
pub use fll::parse_fll;
pub use load::{FisFormat, detect_format, load_path, load_path_with_bytes, parse_as};
pub use matlab::{FisExportError, parse_fis, to_matlab_fis};
pub use mf::{FLL_MF_NAMES, MATLAB_MF_NAMES, Mf, MfError};
pub use ops::{
    Aggregation, AndMethod, DEFAULT_GRID_POINTS, FLL_DEFAULT_RESOLUTION, Grid, GridPlacement,
    Implication, IntegralDefuzz, MAX_GRID_POINTS, MIN_GRID_POINTS, OrMethod, WeightedDefuzz,
};
pub use spec::{FisSpec, parse_toml};
pub use surface::{Surface, SurfaceRequest, surface_csv, surface_svg};
pub use system::{
    Clause, Connective, Fis, FisKind, InputVar, MAX_RULES, MAX_TERMS, MAX_VARIABLES, OutputMethod,
    OutputShape, OutputVar, PRUNE_WEIGHT_BELOW, Rule, Term,
};
