//! The output configuration of an identification and its atomic write (architecture.md §9,
//! models.md §12): the given configuration's text with `leg.plant = "thesis"` and the
//! identified `[leg.thesis]` values, under a provenance comment.

use std::io::Write as _;
use std::path::Path;

use crate::config::Config;

use super::active::ActiveFit;
use super::passive::PassiveFit;
use super::swing::Swing;
use super::{ActiveRequest, PassiveRequest};

/// CRC-32 of a file's bytes (the recording's hash in the provenance comment).
pub fn recording_crc32(path: &Path) -> std::io::Result<u32> {
    Ok(crc32fast::hash(&std::fs::read(path)?))
}

/// `table[key]` as a table, created (or replaced if it was not one).
fn sub<'t>(table: &'t mut toml::Table, key: &str) -> Result<&'t mut toml::Table, String> {
    if !table.get(key).is_some_and(toml::Value::is_table) {
        table.insert(key.to_string(), toml::Value::Table(toml::Table::new()));
    }
    table
        .get_mut(key)
        .and_then(toml::Value::as_table_mut)
        .ok_or_else(|| format!("cannot make [{key}] a table"))
}

fn array(values: &[f64]) -> toml::Value {
    toml::Value::Array(values.iter().map(|v| toml::Value::Float(*v)).collect())
}

/// The configuration's text with `leg.plant = "thesis"`, `edit` applied to `[leg.thesis]`
/// and `header` (comment lines) on top; it must load as a configuration.
fn compose(
    config: &Config,
    header: &str,
    edit: impl FnOnce(&mut toml::Table) -> Result<(), String>,
) -> Result<String, String> {
    let mut doc: toml::Table = config
        .source
        .text
        .parse()
        .map_err(|e: toml::de::Error| e.to_string())?;
    let leg = sub(&mut doc, "leg")?;
    leg.insert("plant".into(), toml::Value::String("thesis".into()));
    edit(sub(leg, "thesis")?)?;
    let body = toml::to_string(&doc).map_err(|e| e.to_string())?;
    let text = format!("{header}# configuration: {}\n\n{body}", config.source.name);
    Config::from_text(
        &text,
        "identified configuration",
        &config.source.base_dir,
        &[],
    )
    .map_err(|e| e.to_string())?;
    Ok(text)
}

/// `# recording: PATH (crc32 X)`.
fn recording_line(path: &Path) -> String {
    let crc =
        recording_crc32(path).map_or_else(|e| format!("unreadable: {e}"), |c| format!("{c:08x}"));
    format!("# recording: {} (crc32 {crc})", path.display())
}

/// The output text of `identify passive`.
pub(super) fn passive_toml(
    req: &PassiveRequest<'_>,
    fit: &PassiveFit,
    swing: &Swing,
    validation: Option<(f64, f64)>,
) -> Result<String, String> {
    let m = &fit.model;
    let held_out = match (req.validate, validation) {
        (Some(p), Some((rms, max))) => {
            format!(
                "# held out: {}, RMS {rms:.3} deg, max {max:.3} deg\n",
                p.display()
            )
        }
        _ => String::new(),
    };
    let header = format!(
        "# fesd identify passive (fesd {ver}), {date}\n\
         {rec}, swing from t = {rel:.2} s, {dur:.1} s fitted\n\
         # fit: RMS {rms:.3} deg, max {max:.3} deg, {ev} evaluations, seed {seed}\n{held_out}",
        ver = env!("CARGO_PKG_VERSION"),
        date = req.date,
        rec = recording_line(req.recording),
        rel = swing.release_s,
        dur = swing.seconds(),
        rms = fit.rms_deg,
        max = fit.max_abs_deg,
        ev = fit.evaluations,
        seed = req.settings.seed,
    );
    compose(req.config, &header, |thesis| {
        thesis.insert("j_kgm2".into(), toml::Value::Float(m.j_kgm2));
        thesis.insert("g_nm".into(), toml::Value::Float(m.g_nm));
        thesis.insert("rest_deg".into(), toml::Value::Float(m.rest_deg));
        let passive = sub(thesis, "passive")?;
        passive.insert("angle_centres_deg".into(), array(m.passive.x.centres()));
        passive.insert("velocity_centres_dps".into(), array(m.passive.y.centres()));
        passive.insert("table".into(), rows(&m.passive.table));
        passive.insert("k_p_nm".into(), toml::Value::Float(m.k_p_nm));
        Ok(())
    })
}

fn rows<const N: usize>(t: &[[f64; N]]) -> toml::Value {
    toml::Value::Array(t.iter().map(|r| array(r)).collect())
}

/// The output text of `identify active`.
pub(super) fn active_toml(
    req: &ActiveRequest<'_>,
    fit: &ActiveFit,
    validation: Option<(f64, f64)>,
) -> Result<String, String> {
    let a = &fit.model.active;
    let held_out = match (req.validate, validation) {
        (Some(p), Some((rms, max))) => {
            format!(
                "# held out: {}, RMS {rms:.3} deg, max {max:.3} deg\n",
                p.display()
            )
        }
        _ => String::new(),
    };
    let header = format!(
        "# fesd identify active (fesd {ver}), {date}\n{rec}\n\
         # fit: RMS {rms:.3} deg, max {max:.3} deg, {rules} of 9 rules, {ev} evaluations, seed {seed}\n\
         # Pareto front: {n} solutions, chosen {chosen}\n{held_out}",
        ver = env!("CARGO_PKG_VERSION"),
        date = req.date,
        rec = recording_line(req.recording),
        rms = fit.rms_deg,
        max = fit.max_abs_deg,
        rules = fit.rules,
        ev = fit.evaluations,
        seed = req.settings.seed,
        n = fit.front.len(),
        chosen = fit.chosen,
    );
    compose(req.config, &header, |thesis| {
        let t = sub(thesis, "active")?;
        t.insert("delay_ms".into(), toml::Value::Float(a.delay_s * 1e3));
        t.insert("t_a_ms".into(), toml::Value::Float(a.t_a_s * 1e3));
        t.insert("pw_thr_us".into(), toml::Value::Float(a.pw_thr_us));
        t.insert("pw_sat_us".into(), toml::Value::Float(a.pw_sat_us));
        t.insert("activation_centres".into(), array(a.fis.x.centres()));
        t.insert("angle_centres_deg".into(), array(a.fis.y.centres()));
        t.insert("table".into(), rows(&a.fis.table));
        t.insert("weights".into(), rows(&a.fis.weights));
        t.insert("k_a_nm".into(), toml::Value::Float(a.k_a_nm));
        Ok(())
    })
}

/// Write `text` to `path` through a temporary file in the same directory and a rename, so
/// that `path` is either absent, the old file, or the complete new one.
pub fn write_atomic(path: &Path, text: &str) -> std::io::Result<()> {
    let dir = path
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    let name = path
        .file_name()
        .map_or_else(|| "out".into(), |n| n.to_string_lossy().into_owned());
    let tmp = dir.join(format!(".{name}.{}.tmp", std::process::id()));
    let result = (|| {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(text.as_bytes())?;
        f.sync_all()?;
        std::fs::rename(&tmp, path)
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result
}
