//! A library names a setting; the command line names its own flag for it, and only where
//! it has that flag (other messages are left as the library wrote them).

mod common;
use common::*;

#[test]
fn settings_are_named_by_the_flags_that_set_them() {
    let d = tmp("flags");
    let out = d.join("o");
    let o = out.to_str().unwrap();
    for (args, want) in [
        (vec!["video", "--input", "none.mp4", "--out", o, "--min-cutoff=-1"], "--min-cutoff must be a positive number of Hz"),
        (vec!["video", "--input", "none.mp4", "--out", o, "--param-beta=-1"], "--param-beta must be a number >= 0"),
        (vec!["video", "--input", "none.mp4", "--out", o, "--iterations", "0"], "--iterations must be 1 to 1000"),
        (vec!["clip", "--render", "--segment", "0.01", "--out", o], "--segment must be 0.05 to 3600 seconds"),
        (vec!["clip", "--render", "--zoom-swing", "5", "--out", o], "--zoom-swing 5 is out of range"),
    ] {
        let (ok, _, e) = wildhand(&args);
        assert!(!ok && e.starts_with("error: ") && e.contains(want) && e.trim().lines().count() == 1, "{args:?}: {e}");
    }
    assert!(!out.exists());
}
