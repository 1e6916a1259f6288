//! Any bytes parsed as a .npy array: an error or an array, never a panic.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let _ = wildhand_model::io::npy::parse_npy(data, "fuzz");
});
