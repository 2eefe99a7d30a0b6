//! The fuzz targets' short run, on the stable compiler: every body of `rtobd::fuzz` over
//! its seeds, deterministic mutations of them and pseudo-random inputs, plus every input
//! the coverage-guided fuzzer ever found failing (`fuzz/regressions/<target>/`). The long
//! runs are `scripts/fuzz.sh` (cargo-fuzz, nightly).

use rtobd::fuzz;

/// Reproducible inputs: the simulation's SplitMix64.
struct Rng(rtobd::sim::Rng);

impl Rng {
    fn new(seed: u64) -> Self {
        Self(rtobd::sim::Rng::new(seed))
    }

    fn next(&mut self) -> u64 {
        self.0.next_u64()
    }

    fn below(&mut self, n: usize) -> usize {
        (self.next() % n as u64) as usize
    }

    fn bytes(&mut self, n: usize) -> Vec<u8> {
        (0..n).map(|_| self.next() as u8).collect()
    }
}

fn root() -> std::path::PathBuf {
    std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// The inputs the fuzzer found failing for `target` (fixed since; each must pass).
fn regressions(target: &str) -> Vec<Vec<u8>> {
    let dir = root().join("fuzz/regressions").join(target);
    let Ok(entries) = std::fs::read_dir(&dir) else {
        return Vec::new();
    };
    entries
        .map(|e| std::fs::read(e.unwrap().path()).unwrap())
        .collect()
}

/// Values that break parsers and range checks.
const EDGE_VALUES: [&str; 14] = [
    "-1",
    "0",
    "-0.0",
    "1e309",
    "nan",
    "inf",
    "-inf",
    "99999999999999999999",
    "4294967296",
    "\"\"",
    "\"x\"",
    "[]",
    "{}",
    "true",
];

/// `seed` changed once: a value replaced by an edge value, a line dropped or doubled,
/// a byte changed, or a cut.
fn mutate(seed: &str, rng: &mut Rng) -> Vec<u8> {
    let lines: Vec<&str> = seed.lines().collect();
    let at = rng.below(lines.len());
    let mut out: Vec<String> = lines.iter().map(|l| l.to_string()).collect();
    match rng.below(5) {
        0 => {
            if let Some((key, _)) = lines[at].split_once(" = ") {
                out[at] = format!("{key} = {}", EDGE_VALUES[rng.below(EDGE_VALUES.len())]);
            }
        }
        1 => {
            out.remove(at);
        }
        2 => out.insert(at, lines[at].to_string()),
        3 => {
            let mut b = seed.as_bytes().to_vec();
            let i = rng.below(b.len());
            b[i] = rng.next() as u8;
            return b;
        }
        _ => {
            let b = seed.as_bytes();
            return b[..rng.below(b.len())].to_vec();
        }
    }
    (out.join("\n") + "\n").into_bytes()
}

#[test]
fn config_text_short_run() {
    let seeds: Vec<String> = ["sim.toml", "rtobd.toml"]
        .iter()
        .map(|f| std::fs::read_to_string(root().join("config").join(f)).unwrap())
        .collect();
    let mut rng = Rng::new(0xC0FF_EE00_1234_5678);
    let (mut accepted, mut refused) = (0u32, 0u32);
    let mut inputs: Vec<Vec<u8>> = seeds.iter().map(|s| s.clone().into_bytes()).collect();
    for _ in 0..1500 {
        inputs.push(mutate(&seeds[rng.below(seeds.len())], &mut rng));
    }
    inputs.extend(regressions("config_text"));
    for input in &inputs {
        if fuzz::config_text(input) {
            accepted += 1;
        } else {
            refused += 1;
        }
    }
    eprintln!(
        "config_text: {} inputs, {accepted} accepted, {refused} refused",
        inputs.len()
    );
    // Both shipped files load; most single mutations are refused, some are harmless.
    assert!(accepted >= 2 && refused > 500, "{accepted} / {refused}");
}

#[test]
fn control_request_short_run() {
    let seeds = [
        "status",
        "stats",
        "estop",
        "clear-fault",
        "mode bilateral",
        "mode identify",
        "identify-velocity master 12.5",
        "identify-velocity slave stop",
        "debug-stall 300",
    ];
    let mut rng = Rng::new(0x5EED_0000_0000_0001);
    let (mut accepted, mut refused) = (0u32, 0u32);
    let mut inputs: Vec<Vec<u8>> = seeds.iter().map(|s| s.as_bytes().to_vec()).collect();
    for _ in 0..20_000 {
        let seed = seeds[rng.below(seeds.len())];
        let input = match rng.below(3) {
            0 => mutate(seed, &mut rng),
            1 => format!(
                "{} {}",
                seed.split(' ').next().unwrap(),
                EDGE_VALUES[rng.below(EDGE_VALUES.len())]
            )
            .into_bytes(),
            _ => {
                let n = rng.below(64);
                rng.bytes(n)
            }
        };
        inputs.push(input);
    }
    inputs.extend(regressions("control_request"));
    for input in &inputs {
        if fuzz::control_request(input) {
            accepted += 1;
        } else {
            refused += 1;
        }
    }
    eprintln!(
        "control_request: {} inputs, {accepted} accepted, {refused} refused",
        inputs.len()
    );
    assert!(accepted > 1000 && refused > 1000, "{accepted} / {refused}");
}

/// Random frame records for the bus-facing bodies, plus their regressions.
fn record_inputs(target: &str, seed: u64, inputs: usize, records: usize) -> Vec<Vec<u8>> {
    let mut rng = Rng::new(seed);
    let mut all: Vec<Vec<u8>> = (0..inputs)
        .map(|_| rng.bytes(records * fuzz::RECORD_BYTES))
        .collect();
    all.extend(regressions(target));
    all
}

#[test]
fn host_decoders_short_run() {
    let mut accepted = 0;
    for input in record_inputs("host_decoders", 0x1111, 200, 500) {
        accepted += fuzz::host_decoders(&input).accepted;
    }
    assert!(accepted > 0);
}

#[test]
fn simulated_drives_short_run() {
    // Random ids rarely address node 5's SDO server: aim half the records at it.
    let mut sent = 0;
    for mut input in record_inputs("sim_cia402_drive", 0x2222, 200, 500) {
        for (i, r) in input.chunks_exact_mut(fuzz::RECORD_BYTES).enumerate() {
            if i % 2 == 0 {
                let id: u16 = [0x000, 0x080, 0x205, 0x305, 0x605, 0x705][i / 2 % 6];
                r[..2].copy_from_slice(&id.to_le_bytes());
            }
        }
        sent += fuzz::sim_cia402_drive(&input);
    }
    assert!(sent > 0, "the CiA 402 drive never answered");
    // Half the records to motor 1, some of them "enter motor mode".
    let mut replies = 0;
    for mut input in record_inputs("sim_mit_drive", 0x3333, 200, 500) {
        for (i, r) in input.chunks_exact_mut(fuzz::RECORD_BYTES).enumerate() {
            if i % 2 == 0 {
                r[..3].copy_from_slice(&[0x01, 0x00, 8]);
                if i % 10 == 0 {
                    r[3..11].copy_from_slice(&[0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFC]);
                }
            }
        }
        replies += fuzz::sim_mit_drive(&input);
    }
    eprintln!("simulated drives: {sent} CiA 402 frames, {replies} MIT replies");
    assert!(replies > 0, "the MIT motor never replied");
}

#[test]
fn bus_error_frame_short_run() {
    let mut decoded = 0;
    for input in record_inputs("bus_error_frame", 0x4444, 100, 1000) {
        decoded += fuzz::bus_error_frame(&input);
    }
    assert!(decoded > 0);
}
