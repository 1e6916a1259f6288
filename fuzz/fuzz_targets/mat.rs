//! Any bytes as an STB .mat label file: an error or joints, never a panic.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let _ = wildhand_data::readers::hand_para_from_bytes(data, std::path::Path::new("fuzz.mat"));
});
