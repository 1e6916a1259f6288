//! Any bytes given to the model loader as an .npz archive: an error or a model, never a panic.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let mut bytes = b"PK".to_vec();
    bytes.extend_from_slice(data);
    let _ = wildhand_model::io::load_bytes(&bytes, std::path::Path::new("fuzz.npz"));
});
