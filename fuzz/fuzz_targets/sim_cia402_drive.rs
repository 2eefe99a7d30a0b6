#![no_main]
libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    let _ = rtobd::fuzz::sim_cia402_drive(data);
});
