//! `fesd fis`: evaluate, plot, show and convert fuzzy systems (`.fis`, `.fll`, `.toml`) from
//! the command line (architecture.md §3, §8).
//!
//! `eval` keeps the stdout contract: one line per input row, the outputs tab-separated in the
//! system's output order at full precision (`{}` of f64 round-trips), nothing else. Notes
//! (pruned rules, fallbacks, clamped inputs) go to stderr and `--quiet` silences them. A
//! malformed row ends the command with one error line naming the row's line (exit 2).

use std::fmt::Write as _;
use std::io::{BufRead, BufWriter, Write};
use std::path::{Path, PathBuf};

use clap::{Args, Subcommand};

use super::{AppError, Outcome};
use crate::fuzzy::{
    Clause, Fis, FisScratch, OutputMethod, OutputShape, PRUNE_WEIGHT_BELOW, Surface,
    SurfaceRequest, load_path, surface_csv, surface_svg, to_matlab_fis,
};

/// Samples per axis of `fis surface` unless `--points` says otherwise.
const DEFAULT_SURFACE_POINTS: usize = 51;

/// Arguments of `fis`.
#[derive(Debug, Args)]
pub struct FisArgs {
    /// What to do with the system.
    #[command(subcommand)]
    pub command: FisCommand,
}

/// The `fis` subcommands.
#[derive(Debug, Subcommand)]
pub enum FisCommand {
    /// Evaluate a system on tab-separated input rows (stdin by default).
    Eval(EvalArgs),
    /// Sample an output over one or two inputs into a CSV table or an SVG heat map.
    Surface(SurfaceArgs),
    /// Print the system: variables, terms, methods and every rule with its weight.
    Show(ShowArgs),
    /// Write the system as MATLAB .fis or as the TOML form.
    Convert(ConvertArgs),
}

/// Arguments of `fis eval`.
#[derive(Debug, Args)]
pub struct EvalArgs {
    /// The system (.fis, .fll or .toml; other names are recognised by content).
    pub file: PathBuf,
    /// Input rows: one row per line, values tab-separated (spaces are accepted too) in the
    /// system's input order; `#` lines are comments, blank lines are skipped. `-` or
    /// absent: stdin.
    #[arg(long, short = 'i', value_name = "TSV")]
    pub input: Option<PathBuf>,
    /// Do not print notes (pruned rules, fallbacks, clamping) to stderr.
    #[arg(long, short = 'q')]
    pub quiet: bool,
}

/// Arguments of `fis surface`.
#[derive(Debug, Args)]
pub struct SurfaceArgs {
    /// The system.
    pub file: PathBuf,
    /// Output file; `.csv` for a table, `.svg` for a plot.
    #[arg(long, short = 'o', value_name = "FILE")]
    pub out: PathBuf,
    /// Input along the horizontal axis (name or 1-based number; default the first).
    #[arg(long, value_name = "INPUT")]
    pub x: Option<String>,
    /// Input along the vertical axis (default the second, if any).
    #[arg(long, value_name = "INPUT")]
    pub y: Option<String>,
    /// Sample a curve over `--x` only.
    #[arg(long, conflicts_with = "y")]
    pub curve: bool,
    /// The output to sample (name or 1-based number; default the first).
    #[arg(long, value_name = "OUTPUT")]
    pub output: Option<String>,
    /// Samples per axis (2..=1001).
    #[arg(long, default_value_t = DEFAULT_SURFACE_POINTS)]
    pub points: usize,
    /// Hold an input at a value instead of the middle of its range (repeatable).
    #[arg(long, value_name = "INPUT=VALUE")]
    pub hold: Vec<String>,
    /// Do not print notes to stderr.
    #[arg(long, short = 'q')]
    pub quiet: bool,
}

/// Arguments of `fis show`.
#[derive(Debug, Args)]
pub struct ShowArgs {
    /// The system.
    pub file: PathBuf,
}

/// Arguments of `fis convert`.
#[derive(Debug, Args)]
pub struct ConvertArgs {
    /// The system.
    pub file: PathBuf,
    /// Output file; `.fis` for MATLAB, `.toml` for the TOML form.
    #[arg(long, short = 'o', value_name = "FILE")]
    pub out: PathBuf,
}

/// Run a `fis` subcommand.
pub(super) fn run(args: &FisArgs) -> Result<Outcome, AppError> {
    match &args.command {
        FisCommand::Eval(a) => eval(a),
        FisCommand::Surface(a) => surface(a),
        FisCommand::Show(a) => show(a),
        FisCommand::Convert(a) => convert(a),
    }
}

fn load(path: &Path) -> Result<Fis, AppError> {
    load_path(path).map_err(|e| AppError::Input(e.to_string()))
}

fn note(quiet: bool, msg: &str) {
    if !quiet {
        eprintln!("fesd: note: {msg}");
    }
}

fn note_pruned(quiet: bool, file: &Path, fis: &Fis) {
    if fis.pruned_count() > 0 {
        note(
            quiet,
            &format!(
                "{}: {} of {} rules pruned (weight < {PRUNE_WEIGHT_BELOW}); see `fesd fis show`",
                file.display(),
                fis.pruned_count(),
                fis.rule_count()
            ),
        );
    }
}

fn excerpt(s: &str) -> String {
    let t: String = s.chars().take(40).collect();
    if s.chars().count() > 40 {
        format!("'{t}...'")
    } else {
        format!("'{t}'")
    }
}

fn write_failed(e: &std::io::Error) -> AppError {
    AppError::Runtime(format!("cannot write the results to stdout ({e})"))
}

fn eval(a: &EvalArgs) -> Result<Outcome, AppError> {
    let fis = load(&a.file)?;
    let (source, reader): (String, Box<dyn BufRead>) = match &a.input {
        Some(p) if p.as_os_str() != "-" => {
            let f = std::fs::File::open(p).map_err(|e| {
                AppError::Input(format!("{}: cannot read the input rows ({e})", p.display()))
            })?;
            (
                p.display().to_string(),
                Box::new(std::io::BufReader::new(f)),
            )
        }
        _ => ("<stdin>".to_string(), Box::new(std::io::stdin().lock())),
    };
    let n_in = fis.inputs().len();
    let names: Vec<&str> = fis.inputs().iter().map(|v| v.name.as_str()).collect();
    let mut scratch = FisScratch::new(&fis);
    let mut inputs = vec![0.0; n_in];
    let mut outputs = vec![0.0; fis.outputs().len()];
    let mut fallbacks = vec![0usize; fis.outputs().len()];
    let (mut rows, mut clamped) = (0usize, 0usize);
    let stdout = std::io::stdout();
    let mut out = BufWriter::new(stdout.lock());
    let mut line_buf = String::new();
    for (index, line) in reader.lines().enumerate() {
        let lineno = index + 1;
        let line = line.map_err(|e| {
            let _ = out.flush();
            AppError::Input(format!("{source}:{lineno}: cannot read the row ({e})"))
        })?;
        let row = line.trim();
        if row.is_empty() || row.starts_with('#') {
            continue;
        }
        let fields: Vec<&str> = row.split(['\t', ' ']).filter(|f| !f.is_empty()).collect();
        let bad = |found: String| {
            AppError::Input(format!(
                "{source}:{lineno}: invalid input row (expected {n_in} tab-separated numbers for {}, found {found})",
                names.join(", ")
            ))
        };
        if fields.len() != n_in {
            let _ = out.flush();
            return Err(bad(format!("{} fields", fields.len())));
        }
        for (slot, field) in inputs.iter_mut().zip(&fields) {
            match field.parse::<f64>() {
                Ok(v) => *slot = v,
                Err(_) => {
                    let _ = out.flush();
                    return Err(bad(excerpt(field)));
                }
            }
        }
        let status = fis
            .eval(&inputs, &mut outputs, &mut scratch)
            .map_err(|e| AppError::Runtime(e.to_string()))?;
        rows += 1;
        if status.clamped_mask() != 0 {
            clamped += 1;
        }
        for (o, count) in fallbacks.iter_mut().enumerate() {
            if status.fallback_used(o) {
                *count += 1;
            }
        }
        line_buf.clear();
        for (k, v) in outputs.iter().enumerate() {
            if k > 0 {
                line_buf.push('\t');
            }
            let _ = write!(line_buf, "{v}");
        }
        line_buf.push('\n');
        out.write_all(line_buf.as_bytes())
            .map_err(|e| write_failed(&e))?;
    }
    out.flush().map_err(|e| write_failed(&e))?;
    drop(out);
    note_pruned(a.quiet, &a.file, &fis);
    for (o, count) in fallbacks.iter().enumerate() {
        if *count > 0 {
            let v = &fis.outputs()[o];
            note(
                a.quiet,
                &format!(
                    "no rule fired for output '{}' in {count} of {rows} rows; its fallback {} was used",
                    v.name, v.fallback
                ),
            );
        }
    }
    if clamped > 0 {
        note(
            a.quiet,
            &format!("{clamped} of {rows} rows had inputs outside their range; they were clamped"),
        );
    }
    Ok(Outcome::Completed)
}

/// A variable given by name or 1-based number.
fn pick(what: &str, given: &str, names: &[&str]) -> Result<usize, AppError> {
    if let Some(i) = names.iter().position(|n| *n == given) {
        return Ok(i);
    }
    match given.parse::<usize>() {
        Ok(k) if (1..=names.len()).contains(&k) => Ok(k - 1),
        _ => Err(AppError::Usage(format!(
            "no {what} '{given}' (expected one of {} or 1..={})",
            names.join(", "),
            names.len()
        ))),
    }
}

fn surface(a: &SurfaceArgs) -> Result<Outcome, AppError> {
    let ext = a
        .out
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase);
    let svg = match ext.as_deref() {
        Some("svg") => true,
        Some("csv") => false,
        _ => {
            return Err(AppError::Usage(format!(
                "--out {}: expected a .csv or .svg file",
                a.out.display()
            )));
        }
    };
    let fis = load(&a.file)?;
    let in_names: Vec<&str> = fis.inputs().iter().map(|v| v.name.as_str()).collect();
    let out_names: Vec<&str> = fis.outputs().iter().map(|v| v.name.as_str()).collect();
    let x = match &a.x {
        Some(s) => pick("input", s, &in_names)?,
        None => 0,
    };
    let y = match (&a.y, a.curve) {
        (Some(s), _) => Some(pick("input", s, &in_names)?),
        (None, true) => None,
        (None, false) => (0..in_names.len()).find(|i| *i != x),
    };
    let output = match &a.output {
        Some(s) => pick("output", s, &out_names)?,
        None => 0,
    };
    let mut req = SurfaceRequest::centred(&fis, x, y, output, a.points);
    for h in &a.hold {
        let Some((name, value)) = h.split_once('=') else {
            return Err(AppError::Usage(format!("--hold {h}: expected INPUT=VALUE")));
        };
        let i = pick("input", name.trim(), &in_names)?;
        req.hold[i] = value.trim().parse::<f64>().map_err(|_| {
            AppError::Usage(format!("--hold {h}: '{}' is not a number", value.trim()))
        })?;
    }
    let s = Surface::compute(&fis, &req).map_err(|e| AppError::Usage(e.to_string()))?;
    let text = if svg {
        surface_svg(&s)
    } else {
        surface_csv(&s)
    };
    std::fs::write(&a.out, text).map_err(|e| {
        AppError::Runtime(format!(
            "{}: cannot write the surface ({e})",
            a.out.display()
        ))
    })?;
    note_pruned(a.quiet, &a.file, &fis);
    if s.fallbacks > 0 {
        note(
            a.quiet,
            &format!(
                "no rule fired at {} of {} samples; the fallback was used there",
                s.fallbacks,
                s.values.len()
            ),
        );
    }
    let held: Vec<String> = fis
        .inputs()
        .iter()
        .enumerate()
        .filter(|(i, _)| *i != x && Some(*i) != y)
        .map(|(i, v)| format!("{}={}", v.name, req.hold[i]))
        .collect();
    let over = match y {
        Some(y) => format!("{} x {}", in_names[x], in_names[y]),
        None => in_names[x].to_string(),
    };
    println!(
        "wrote {} over {over} ({} points per axis{}) to {}",
        out_names[output],
        a.points,
        if held.is_empty() {
            String::new()
        } else {
            format!("; held {}", held.join(", "))
        },
        a.out.display()
    );
    Ok(Outcome::Completed)
}

fn params(v: &[f64]) -> String {
    let p: Vec<String> = v.iter().map(|x| format!("{x}")).collect();
    format!("[{}]", p.join(" "))
}

fn show(a: &ShowArgs) -> Result<Outcome, AppError> {
    let fis = load(&a.file)?;
    let mut s = String::new();
    let _ = writeln!(
        s,
        "{} ({}) from {}",
        if fis.name().is_empty() {
            "(unnamed)"
        } else {
            fis.name()
        },
        fis.kind(),
        a.file.display()
    );
    let implication = if fis.kind() == crate::fuzzy::FisKind::Sugeno {
        String::new()
    } else {
        format!(", implication {}", fis.implication().matlab_name())
    };
    let _ = writeln!(
        s,
        "  AND {}, OR {}{implication}; inputs are clamped to their range",
        fis.and_method().matlab_name(),
        fis.or_method().matlab_name(),
    );
    let _ = writeln!(s, "inputs");
    for (i, v) in fis.inputs().iter().enumerate() {
        let _ = writeln!(s, "  {} {} [{}, {}]", i + 1, v.name, v.lo, v.hi);
        for (k, t) in v.terms.iter().enumerate() {
            let _ = writeln!(
                s,
                "      {} {} {} {}",
                k + 1,
                t.name,
                t.shape.matlab_name(),
                params(&t.shape.matlab_params())
            );
        }
    }
    let _ = writeln!(s, "outputs");
    for (o, v) in fis.outputs().iter().enumerate() {
        let method = match v.method {
            OutputMethod::Mamdani {
                aggregation,
                defuzz,
                grid,
            } => format!(
                "aggregation {}, {} on {grid}",
                aggregation.matlab_name(),
                defuzz.matlab_name()
            ),
            OutputMethod::Sugeno { defuzz } => defuzz.matlab_name().to_string(),
        };
        let _ = writeln!(
            s,
            "  {} {} [{}, {}]: {method}; fallback {}{}",
            o + 1,
            v.name,
            v.lo,
            v.hi,
            v.fallback,
            if v.clamp {
                "; clamped to its range"
            } else {
                ""
            }
        );
        for (k, t) in v.terms.iter().enumerate() {
            let shape = match &t.shape {
                OutputShape::Mf(mf) => {
                    format!("{} {}", mf.matlab_name(), params(&mf.matlab_params()))
                }
                OutputShape::Constant(c) => format!("constant {c}"),
                OutputShape::Linear(p) => format!("linear {}", params(p)),
            };
            let _ = writeln!(s, "      {} {} {shape}", k + 1, t.name);
        }
    }
    let _ = writeln!(
        s,
        "rules: {} ({} active, {} pruned: weight < {PRUNE_WEIGHT_BELOW})",
        fis.rule_count(),
        fis.active_rule_count(),
        fis.pruned_count()
    );
    let width = fis.rule_count().to_string().len();
    for (r, rule) in fis.rules().iter().enumerate() {
        let codes: Vec<String> = rule
            .when
            .iter()
            .chain(&rule.then)
            .map(|c: &Clause| c.matlab_code().to_string())
            .collect();
        // The weight has its own column; drop rule_text's " with W" suffix.
        let text = fis.rule_text(r);
        let suffix = format!(" with {}", rule.weight);
        let text = text.strip_suffix(&suffix).unwrap_or(&text);
        let _ = writeln!(
            s,
            "  {:>width$}  w={:<6} {}{}   [{}]",
            r + 1,
            rule.weight,
            text,
            if fis.is_pruned(r) { "   PRUNED" } else { "" },
            codes.join(" ")
        );
    }
    print!("{s}");
    Ok(Outcome::Completed)
}

fn convert(a: &ConvertArgs) -> Result<Outcome, AppError> {
    let ext = a
        .out
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase);
    let fis = load(&a.file)?;
    let text = match ext.as_deref() {
        Some("fis") => to_matlab_fis(&fis).map_err(|e| AppError::Input(e.to_string()))?,
        Some("toml") => {
            let spec = crate::fuzzy::FisSpec::from_fis(&fis)
                .map_err(|e| AppError::Input(e.to_string()))?;
            toml::to_string(&spec)
                .map_err(|e| AppError::Runtime(format!("cannot write TOML ({e})")))?
        }
        _ => {
            return Err(AppError::Usage(format!(
                "--out {}: expected a .fis or .toml file",
                a.out.display()
            )));
        }
    };
    std::fs::write(&a.out, text)
        .map_err(|e| AppError::Runtime(format!("{}: cannot write ({e})", a.out.display())))?;
    println!("wrote {}", a.out.display());
    Ok(Outcome::Completed)
}
