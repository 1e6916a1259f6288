//! `builtin(side)` before and after the process's shared copy of the built-in hand exists
//! (its own test binary, so that nothing has made that copy before it starts): every copy
//! equals the generated hand, or its mirror image, to the last bit, whether it was read
//! from the disk cache for the caller alone, cloned from the shared copy, or generated
//! because the cache file was damaged.

use wildhand_model::Side;
use wildhand_model::builtin::{builtin, builtin_right, generate, load_or_generate};

#[test]
fn copies_equal_the_generated_hand_before_and_after_the_shared_copy_is_made() {
    let dir = std::env::temp_dir().join(format!("wildhand-builtin-copies-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("builtin.npz");
    // SAFETY: this binary's one test sets the variable before anything reads it.
    unsafe { std::env::set_var("WILDHAND_BUILTIN_CACHE", &file) };
    let right = generate();
    let left = right.mirrored();
    // Read from the cache file, no shared copy yet.
    assert_eq!(load_or_generate(Some(&file)), right);
    assert_eq!(builtin(Side::Right), right);
    assert_eq!(builtin(Side::Left), left);
    // A damaged file: the shared copy is generated, the file written again.
    let bytes = std::fs::read(&file).unwrap();
    std::fs::write(&file, &bytes[..bytes.len() / 2]).unwrap();
    assert_eq!(builtin(Side::Right), right);
    assert_eq!(std::fs::read(&file).unwrap(), bytes);
    // Cloned from the shared copy.
    assert_eq!(*builtin_right(), right);
    assert_eq!(builtin(Side::Right), right);
    assert_eq!(builtin(Side::Left), left);
    let _ = std::fs::remove_dir_all(&dir);
}
