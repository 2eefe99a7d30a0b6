#![no_main]
libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    let _ = rtobd::fuzz::host_decoders(data);
});
