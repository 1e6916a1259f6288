//! Any bytes given to the model loader as a pickle: an error or a model, never a panic.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let mut bytes = vec![0x80, 2];
    bytes.extend_from_slice(data);
    let _ = wildhand_model::io::load_bytes(&bytes, std::path::Path::new("fuzz.pkl"));
    let _ = wildhand_model::io::pickle::parse(data);
});
