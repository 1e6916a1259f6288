//! The one place every test in the workspace decides to skip for want of something outside
//! the repository (the detector's models, ffmpeg, a browser, `../shared/reference`). Not
//! part of the library's interface: it lives here, in the crate every other crate depends
//! on, so that each test file reaches it without a dependency of its own.
//!
//! A missing dependency skips its test, printing `skipped: ...` on stderr and appending the
//! same line to the file `$WILDHAND_SKIP_LOG` names (`.ci/run` counts them there: cargo
//! shows a passing test's stderr to no one). Under the dependency's `WILDHAND_REQUIRE_*`
//! variable, or `WILDHAND_REQUIRE_ALL` (which implies every one; `.ci/run` sets it under
//! `CI=true`), it fails the test instead. The Python tests' `need` follows the same rules.

use std::io::Write;
use std::path::PathBuf;

/// The detector's models: `WILDHAND_REQUIRE_MODELS`.
pub const MODELS: &str = "WILDHAND_REQUIRE_MODELS";
/// `ffmpeg` on the `PATH`: `WILDHAND_REQUIRE_FFMPEG`.
pub const FFMPEG: &str = "WILDHAND_REQUIRE_FFMPEG";
/// Node, playwright-core, the glTF validator and Chromium: `WILDHAND_REQUIRE_BROWSER`.
pub const BROWSER: &str = "WILDHAND_REQUIRE_BROWSER";
/// The reference folder, `../shared/reference`: `WILDHAND_REQUIRE_REFERENCE`.
pub const REFERENCE: &str = "WILDHAND_REQUIRE_REFERENCE";

fn is_set(v: Option<std::ffi::OsString>) -> bool {
    v.is_some_and(|v| !v.is_empty() && v != "0")
}

/// [`required`] with the environment read through `env`.
fn required_in(var: &str, env: &dyn Fn(&str) -> Option<std::ffi::OsString>) -> bool {
    is_set(env(var)) || is_set(env("WILDHAND_REQUIRE_ALL"))
}

/// Whether a missing dependency of `var`'s kind fails: `var` or `WILDHAND_REQUIRE_ALL` is
/// set (to anything but empty or `0`).
pub fn required(var: &str) -> bool {
    required_in(var, &|v| std::env::var_os(v))
}

/// Prints `line` on stderr and appends it to `log`, when there is one.
fn report(line: &str, log: Option<&std::path::Path>) {
    eprintln!("{line}");
    if let Some(log) = log {
        let mut f = std::fs::OpenOptions::new().create(true).append(true).open(log).unwrap_or_else(|e| panic!("WILDHAND_SKIP_LOG {}: {e}", log.display()));
        writeln!(f, "{line}").unwrap();
    }
}

/// `present`, or else the skip for want of `what` (see the module): panics when
/// [`required`]`(var)`, otherwise reports the skip and returns `false`.
#[track_caller]
pub fn require_or_skip(present: bool, var: &str, what: &str) -> bool {
    if present {
        return true;
    }
    let at = std::panic::Location::caller();
    assert!(!required(var), "{what} is required ({var} or WILDHAND_REQUIRE_ALL is set), at {}:{}", at.file(), at.line());
    let log = std::env::var_os("WILDHAND_SKIP_LOG").filter(|l| !l.is_empty()).map(PathBuf::from);
    report(&format!("skipped: {}:{}: no {what}", at.file(), at.line()), log.as_deref());
    false
}

/// The reference folder: `../shared/reference` beside the repository.
pub fn reference_root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared/reference")
}

/// `rel` inside the reference folder when it is there, else the skip ([`REFERENCE`]).
#[track_caller]
pub fn reference(rel: &str) -> Option<PathBuf> {
    let p = reference_root().join(rel);
    require_or_skip(p.exists(), REFERENCE, &p.display().to_string()).then_some(p)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_variable_or_require_all_makes_a_dependency_required() {
        let env = |pairs: &'static [(&'static str, &'static str)]| move |v: &str| pairs.iter().find(|p| p.0 == v).map(|p| std::ffi::OsString::from(p.1));
        assert!(!required_in(MODELS, &env(&[])));
        assert!(required_in(MODELS, &env(&[(MODELS, "1")])));
        assert!(!required_in(MODELS, &env(&[(FFMPEG, "1")])), "one variable requires its own kind only");
        assert!(required_in(FFMPEG, &env(&[("WILDHAND_REQUIRE_ALL", "1")])), "ALL implies every kind");
        assert!(!required_in(MODELS, &env(&[(MODELS, "0"), ("WILDHAND_REQUIRE_ALL", "")])), "0 and empty are unset");
        // A present dependency never skips, whatever is required.
        assert!(require_or_skip(true, MODELS, "models"));
    }

    #[test]
    fn a_skip_is_appended_to_the_log() {
        let log = std::env::temp_dir().join(format!("wildhand-skip-log-{}", std::process::id()));
        let _ = std::fs::remove_file(&log);
        report("skipped: a", Some(&log));
        report("skipped: b", Some(&log));
        assert_eq!(std::fs::read_to_string(&log).unwrap(), "skipped: a\nskipped: b\n");
        std::fs::remove_file(&log).unwrap();
    }
}
