//! Writers that never leave a half-written file, and folder listings.

use std::io::Write;
use std::path::{Path, PathBuf};

fn dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("wildhand-io-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// The names in a folder, sorted (hidden temporary files included).
fn names(d: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(d).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect();
    v.sort();
    v
}

#[test]
fn an_atomic_write_replaces_the_file_whole_and_leaves_nothing_else() {
    let d = dir("atomic");
    let p = d.join("sub/out.bin");
    wildhand_io::write_atomic(&p, b"first").unwrap();
    wildhand_io::write_atomic(&p, b"second, longer").unwrap();
    assert_eq!(std::fs::read(&p).unwrap(), b"second, longer");
    assert_eq!(names(&d.join("sub")), ["out.bin"]);
    // Into a "folder" that is a file: an error naming the path, and no temporary file.
    let blocked = d.join("sub/out.bin/inner.txt");
    let e = wildhand_io::write_atomic(&blocked, b"x").unwrap_err().to_string();
    assert!(e.contains("out.bin"), "{e}");
    assert_eq!(names(&d.join("sub")), ["out.bin"]);
    // A path with no file name is refused by name.
    let e = wildhand_io::write_atomic(Path::new("/"), b"x").unwrap_err().to_string();
    assert!(e.contains("not a file path"), "{e}");
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn json_is_written_indented_with_a_final_newline_and_reads_back() {
    let d = dir("json");
    let p = d.join("v.json");
    let v = serde_json::json!({"a": [1, 2.5, -3], "b": {"c": "d"}});
    wildhand_io::write_json(&p, &v).unwrap();
    let text = std::fs::read_to_string(&p).unwrap();
    assert!(text.ends_with("}\n") && text.contains("\n  \"a\""), "{text:?}");
    assert_eq!(serde_json::from_str::<serde_json::Value>(&text).unwrap(), v);
    // A map serde cannot write as JSON (non-string keys) is an error naming the file, and
    // nothing is written.
    let bad: std::collections::BTreeMap<(i32, i32), i32> = [((1, 2), 3)].into();
    let e = wildhand_io::write_json(&d.join("bad.json"), &bad).unwrap_err().to_string();
    assert!(e.contains("bad.json"), "{e}");
    assert_eq!(names(&d), ["v.json"]);
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn a_stream_appears_only_when_committed() {
    let d = dir("stream");
    let p = d.join("labels.jsonl");
    // Dropped before commit (an error on the way): no file at all, not even the partial one.
    {
        let mut s = wildhand_io::StreamFile::create(&p).unwrap();
        s.line("{\"n\": 0}").unwrap();
        assert!(!p.exists(), "not visible before the commit");
        assert_eq!(names(&d).len(), 1, "one hidden partial file while writing");
    }
    assert!(names(&d).is_empty(), "{:?}", names(&d));
    // Committed: every line, in order, and nothing else in the folder.
    let mut s = wildhand_io::StreamFile::create(&p).unwrap();
    for n in 0..1000 {
        s.line(&format!("{{\"n\": {n}}}")).unwrap();
    }
    write!(s, "tail").unwrap();
    assert_eq!(s.target(), p.as_path());
    assert_eq!(s.commit().unwrap(), p);
    let text = std::fs::read_to_string(&p).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines.len(), 1001);
    assert_eq!(lines[999], "{\"n\": 999}");
    assert_eq!(lines[1000], "tail");
    assert_eq!(names(&d), ["labels.jsonl"]);
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn a_folder_lists_its_files_of_the_asked_extensions_in_name_order() {
    let d = dir("list");
    for n in ["b.JPG", "a.png", "c.jpeg", "notes.txt", "d.png.bak", "e"] {
        std::fs::write(d.join(n), b"x").unwrap();
    }
    let got: Vec<String> = wildhand_io::list_files(&d, wildhand_io::PHOTO_EXTENSIONS).unwrap().iter().map(|p| p.file_name().unwrap().to_string_lossy().into_owned()).collect();
    assert_eq!(got, ["a.png", "b.JPG", "c.jpeg"]);
    let e = wildhand_io::list_files(&d.join("missing"), &["png"]).unwrap_err().to_string();
    assert!(e.contains("missing: cannot list the folder"), "{e}");
    let _ = std::fs::remove_dir_all(&d);
}
