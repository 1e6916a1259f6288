//! Any text as Dexter+Object / EgoDexter fingertip annotations.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(s) = std::str::from_utf8(data) {
        let p = std::path::Path::new("fuzz.txt");
        let _ = wildhand_data::readers::parse_fingertip_text(s, 2, 32001.0, p);
        let _ = wildhand_data::readers::parse_fingertip_text(s, 3, 0.0, p);
    }
});
