//! The HTML pages in a real browser: headless Chromium (Debian's), driven by
//! `tests/browser/check_page.mjs` (playwright-core from npm). The demo's page shows its
//! hand where the photo's hand is and turns it on a drag; a photo with two hands shows
//! both, each in its place; an evaluation's page shows its worst cases in 3D; and the
//! check itself fails on a page whose script breaks or whose canvas stays blank.
//!
//! Needs `node`, `tests/browser/node_modules` (`npm ci --prefix tests/browser`) and
//! Chromium (`apt-get install chromium`, or `CHROMIUM=/path`); without them the tests are
//! skipped, and under WILDHAND_REQUIRE_BROWSER (as `.ci/run` sets it) they fail.

mod common;
use common::*;

use std::path::{Path, PathBuf};
use std::process::Command;

/// Whether the browser and its driver are here.
#[track_caller]
fn have_browser() -> bool {
    let chromium = std::env::var_os("CHROMIUM").map(PathBuf::from).unwrap_or_else(|| PathBuf::from("/usr/bin/chromium"));
    let driver = repo().join("tests/browser/node_modules/playwright-core");
    let node = Command::new("node").arg("--version").output().is_ok_and(|o| o.status.success());
    let missing: Vec<String> = [
        (!node).then(|| "node".to_string()),
        (!driver.exists()).then(|| format!("{} (npm ci --prefix tests/browser)", driver.display())),
        (!chromium.exists()).then(|| format!("{} (apt-get install chromium, or set CHROMIUM)", chromium.display())),
    ]
    .into_iter()
    .flatten()
    .collect();
    wildhand_model::testing::require_or_skip(missing.is_empty(), wildhand_model::testing::BROWSER, &missing.join(", "))
}

/// Runs the page check: whether it passed, and its measurements.
fn check(page: &Path, args: &[&str]) -> (bool, serde_json::Value) {
    let o = Command::new("node").arg(repo().join("tests/browser/check_page.mjs")).arg(page).args(args).output().unwrap();
    let stdout = String::from_utf8_lossy(&o.stdout);
    let v = serde_json::from_str(stdout.trim()).unwrap_or_else(|_| panic!("check_page.mjs printed {stdout:?}, stderr {}", String::from_utf8_lossy(&o.stderr)));
    (o.status.success(), v)
}

#[test]
fn the_demo_page_shows_its_hand_in_place_and_turns_it() {
    if !have_browser() || !have_models() {
        return;
    }
    let d = tmp("demo");
    let out = d.join("demo");
    let (ok, _, err) = wildhand(&["demo", "--out", out.to_str().unwrap(), "--count", "1", "--quiet"]);
    assert!(ok, "{err}");
    let page = out.join("index.html");
    let (ok, m) = check(&page, &["--hands", "1"]);
    assert!(ok, "{m}");
    // Where the overlay puts the hand: most of its projected box is drawn over, in its colour.
    assert!(m["coverage"][0].as_f64().unwrap() > 0.25 && m["hue_match"][0].as_f64().unwrap() > 0.7, "{m}");
    assert_eq!(m["outside_share"].as_f64(), Some(0.0), "{m}");
    assert_eq!(m["console_errors"], 0);
    // The check fails on a script error and on a blank canvas.
    let html = std::fs::read_to_string(&page).unwrap();
    for (name, from, to, want) in [("script", "new THREE.GLTFLoader()", "new THREE.NoSuchLoader()", "console error"), ("blank", "v.r.render(scene, v.camera);", "", "draws nothing")] {
        assert!(html.contains(from), "{from}");
        let broken = d.join(name);
        std::fs::create_dir_all(&broken).unwrap();
        std::fs::write(broken.join("index.html"), html.replace(from, to)).unwrap();
        std::fs::copy(out.join("hands.json"), broken.join("hands.json")).unwrap();
        let (ok, m) = check(&broken.join("index.html"), &["--hands", "1"]);
        assert!(!ok, "{name}: {m}");
        assert!(m["failures"].as_array().unwrap().iter().any(|f| f.as_str().unwrap().contains(want)), "{name}: {m}");
    }
}

#[test]
fn a_photo_with_two_hands_shows_both_each_in_its_place() {
    let Some(photo) = wildhand_model::testing::reference("wild/image_1.jpg") else { return };
    if !have_browser() || !have_models() {
        return;
    }
    let out = tmp("two").join("r");
    let (ok, _, err) = wildhand(&["reconstruct", photo.to_str().unwrap(), "--out", out.to_str().unwrap(), "--html", "--quiet"]);
    assert!(ok, "{err}");
    let (ok, m) = check(&out.join("index.html"), &["--hands", "2"]);
    assert!(ok, "{m}");
    for k in 0..2 {
        assert!(m["coverage"][k].as_f64().unwrap() > 0.25, "hand {}: {m}", k + 1);
    }
}

#[test]
fn an_eval_page_shows_its_worst_cases_in_3d() {
    if !have_browser() {
        return;
    }
    let d = tmp("eval");
    let data = d.join("data");
    let (ok, _, err) = wildhand(&["synth", "--out", data.to_str().unwrap(), "--count", "6", "--quiet"]);
    assert!(ok, "{err}");
    let fits = d.join("fits");
    let (ok, _, err) = wildhand(&["fit2d", "--keypoints", data.join("labels.jsonl").to_str().unwrap(), "--out", fits.to_str().unwrap(), "--quiet"]);
    assert!(ok, "{err}");
    let out = d.join("eval");
    let (ok, _, err) = wildhand(&["eval", "--dataset", "synth", "--root", data.to_str().unwrap(), "--predictions", fits.to_str().unwrap(), "--out", out.to_str().unwrap(), "--html", "--worst", "4"]);
    assert!(ok, "{err}");
    let (ok, m) = check(&out.join("index.html"), &["--cases", "4"]);
    assert!(ok, "{m}");
}
