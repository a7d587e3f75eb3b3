//! The systemd units (systemd/fesd.service, systemd/fesd@.service) pass `systemd-analyze
//! verify`, keep the settings the real-time daemon depends on, and stay well hardened
//! (`systemd-analyze security`). Skips when systemd-analyze is not installed.

use std::path::{Path, PathBuf};
use std::process::Command;

fn systemd_analyze() -> Option<&'static str> {
    let p = ["/usr/bin/systemd-analyze", "/bin/systemd-analyze"]
        .into_iter()
        .find(|p| Path::new(p).exists());
    if p.is_none() {
        eprintln!("SKIP: systemd-analyze is not installed");
    }
    p
}

fn unit_text(name: &str) -> String {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("systemd")
        .join(name);
    std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// The unit with ExecStart pointing at the binary under test (verify checks that the command
/// exists and is executable), written to a temporary directory.
fn staged(dir: &Path, name: &str) -> PathBuf {
    let text = unit_text(name).replace("/usr/local/bin/fesd", env!("CARGO_BIN_EXE_fesd"));
    let path = dir.join(name);
    std::fs::write(&path, text).expect("write unit");
    path
}

#[test]
fn the_units_pass_systemd_analyze_verify() {
    let Some(sa) = systemd_analyze() else { return };
    let dir = tempfile::tempdir().expect("tempdir");
    for name in ["fesd.service", "fesd@.service"] {
        let unit = staged(dir.path(), name);
        let out = Command::new(sa)
            .arg("verify")
            .arg(&unit)
            .current_dir(dir.path())
            .output()
            .expect("systemd-analyze runs");
        assert!(
            out.status.success() && out.stderr.is_empty(),
            "{name}: {}{}",
            String::from_utf8_lossy(&out.stdout),
            String::from_utf8_lossy(&out.stderr)
        );
    }
}

#[test]
fn the_units_keep_what_the_real_time_daemon_needs() {
    for name in ["fesd.service", "fesd@.service"] {
        let text = unit_text(name);
        let lines: Vec<&str> = text.lines().map(str::trim).collect();
        for want in [
            "Type=notify",
            "LimitRTPRIO=98",
            "LimitMEMLOCK=infinity",
            "RemoveIPC=no",
            "RestrictRealtime=no",
            "PrivateTmp=no",
            "User=fesd",
            "SupplementaryGroups=dialout",
            "Restart=no",
            "SuccessExitStatus=3",
            "DeviceAllow=char-ttyUSB rw",
            "DeviceAllow=/dev/cpu_dma_latency rw",
        ] {
            assert!(lines.contains(&want), "{name} lacks {want}");
        }
        assert!(
            lines.iter().any(|l| l.starts_with("WatchdogSec=")),
            "{name}: no watchdog"
        );
        assert!(
            lines
                .iter()
                .any(|l| l.starts_with("ReadWritePaths=") && l.contains("/dev/shm"))
        );
    }
    let tmpl = unit_text("fesd@.service");
    assert!(tmpl.contains("--config /etc/fesd/%i.toml --set telemetry.instance=%i"));
}

#[test]
fn the_template_unit_is_well_hardened() {
    let Some(sa) = systemd_analyze() else { return };
    let dir = tempfile::tempdir().expect("tempdir");
    let unit = staged(dir.path(), "fesd@.service");
    let out = Command::new(sa)
        .args(["security", "--offline=yes"])
        .arg(&unit)
        .current_dir(dir.path())
        .output()
        .expect("systemd-analyze runs");
    let text = String::from_utf8_lossy(&out.stdout);
    let exposure: f64 = text
        .lines()
        .find_map(|l| l.split("Overall exposure level for ").nth(1))
        .and_then(|rest| rest.split(": ").nth(1))
        .and_then(|v| v.split_whitespace().next())
        .and_then(|v| v.parse().ok())
        .unwrap_or_else(|| panic!("no exposure level in:\n{text}"));
    eprintln!("systemd-analyze security: fesd@.service exposure {exposure}");
    // 1.1 ("OK") with systemd 252; anything above 3 means hardening was lost.
    assert!(exposure <= 3.0, "exposure {exposure}:\n{text}");
}

#[test]
fn the_install_script_stages_binary_units_rules_and_configuration() {
    let stage = tempfile::tempdir().expect("tempdir");
    let script = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("scripts/install");
    let out = Command::new("bash")
        .arg(&script)
        .args([
            "--destdir",
            stage.path().to_str().expect("utf-8"),
            "--prefix",
            "/opt/fesd",
        ])
        .args(["--binary", env!("CARGO_BIN_EXE_fesd")])
        .output()
        .expect("bash runs");
    assert!(
        out.status.success(),
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    let root = stage.path();
    for file in [
        "opt/fesd/bin/fesd",
        "etc/systemd/system/fesd.service",
        "etc/systemd/system/fesd@.service",
        "etc/tmpfiles.d/fesd.conf",
        "etc/udev/rules.d/60-fesd.rules",
        "etc/fesd/subject.toml",
        "opt/fesd/share/doc/fesd/README.md",
    ] {
        assert!(root.join(file).is_file(), "{file} not staged");
    }
    let unit = std::fs::read_to_string(root.join("etc/systemd/system/fesd@.service"))
        .expect("staged unit");
    assert!(unit.contains("ExecStart=/opt/fesd/bin/fesd run --config /etc/fesd/%i.toml"));
    let rules =
        std::fs::read_to_string(root.join("etc/udev/rules.d/60-fesd.rules")).expect("rules");
    assert!(rules.contains("ATTR{latency_timer}=\"1\""));
    assert!(rules.contains("SYMLINK+=\"fesd-stim\"") && rules.contains("SYMLINK+=\"fesd-gonio\""));
}
