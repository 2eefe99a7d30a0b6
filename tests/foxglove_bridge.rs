//! `rtob-log --foxglove`: a WebSocket client speaking Foxglove's protocol (as Foxglove
//! Studio does) connects, sees both topics advertised with the MCAP recordings' schemas,
//! subscribes to the estimates and receives them, values intact, from a publisher in
//! another process's shared memory.

use rtobd::ipc::record::{estimate_json_schema, status_json_schema, ESTIMATE_TOPIC, STATUS_TOPIC};
use rtobd::ipc::{AxisEstimate, EstimatePublisher, EstimateSample, Mode};
use rtobd::testing::ChildProcess;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};
use tungstenite::client::IntoClientRequest;
use tungstenite::Message;

/// The sample of cycle `c`: axis k at position c/1000 + k rad, RTOB -k/100 N*m.
fn sample(c: u64) -> EstimateSample {
    let mut s = EstimateSample {
        axis_count: 2,
        cycle: c,
        mode: Mode::Hold.as_u32(),
        ..EstimateSample::default()
    };
    for k in 0..2 {
        s.axes[k] = AxisEstimate {
            position_rad: c as f64 / 1000.0 + k as f64,
            rtob_nm: -(k as f64) / 100.0,
            ..AxisEstimate::default()
        };
    }
    s
}

#[test]
fn a_foxglove_client_subscribes_and_receives_the_estimates() {
    let prefix = format!("rtobd-test-foxglove-{}", std::process::id());
    let ipc = rtobd::testing::TestIpcDir::new();
    // A stand-in for the daemon: counting samples at about 1 kHz.
    let stop = Arc::new(AtomicBool::new(false));
    let publisher = {
        let (stop, service, dir) = (stop.clone(), format!("{prefix}/estimate"), (*ipc).clone());
        std::thread::spawn(move || {
            let mut p = EstimatePublisher::new(&dir, &service).expect("publisher");
            let mut c = 0u64;
            while !stop.load(Ordering::Relaxed) {
                let _ = p.publish(&sample(c));
                c += 1;
                std::thread::sleep(Duration::from_millis(1));
            }
        })
    };
    let mut cmd = std::process::Command::new(env!("CARGO_BIN_EXE_rtob-log"));
    cmd.args(["--foxglove", "0", "--duration", "30"])
        .arg("--socket")
        .arg(ipc.socket())
        .args(["--service", &format!("{prefix}/estimate")])
        .args(["--status-service", &format!("{prefix}/status")]);
    let mut log = ChildProcess::spawn(cmd, String::new());
    let line = log.wait_for(
        "Foxglove WebSocket server on ws://",
        Duration::from_secs(20),
    );
    let url = line[line.find("ws://").unwrap()..].trim().to_string();

    let mut request = url.as_str().into_client_request().unwrap();
    request
        .headers_mut()
        .insert("Sec-WebSocket-Protocol", "foxglove.sdk.v1".parse().unwrap());
    let (mut ws, response) = tungstenite::connect(request).expect("connect");
    assert_eq!(
        response.headers()["Sec-WebSocket-Protocol"],
        "foxglove.sdk.v1"
    );
    if let tungstenite::stream::MaybeTlsStream::Plain(s) = ws.get_mut() {
        s.set_read_timeout(Some(Duration::from_secs(10))).unwrap();
    }
    let read_json = |ws: &mut tungstenite::WebSocket<_>| -> serde_json::Value {
        loop {
            match ws.read().expect("a message within 10 s") {
                Message::Text(t) => return serde_json::from_str(&t).unwrap(),
                Message::Ping(_) | Message::Pong(_) => continue,
                other => panic!("expected a text message, got {other:?}"),
            }
        }
    };
    // serverInfo, then the advertisement of both channels.
    let mut channels = Vec::new();
    while channels.len() < 2 {
        let m = read_json(&mut ws);
        if m["op"] == "advertise" {
            channels.extend(m["channels"].as_array().unwrap().iter().cloned());
        }
    }
    let by_topic = |t: &str| {
        channels
            .iter()
            .find(|c| c["topic"] == t)
            .unwrap_or_else(|| panic!("{t} not advertised: {channels:?}"))
            .clone()
    };
    let (est, st) = (by_topic(ESTIMATE_TOPIC), by_topic(STATUS_TOPIC));
    for (c, name, schema) in [
        (&est, "rtobd.EstimateSample", estimate_json_schema()),
        (&st, "rtobd.StatusSample", status_json_schema()),
    ] {
        assert_eq!(c["encoding"], "json");
        assert_eq!(c["schemaName"], name);
        assert_eq!(c["schemaEncoding"], "jsonschema");
        assert_eq!(c["schema"], schema.as_str());
    }
    let subscribe = serde_json::json!({
        "op": "subscribe",
        "subscriptions": [{"id": 7, "channelId": est["id"]}],
    });
    ws.send(Message::Text(subscribe.to_string().into()))
        .unwrap();

    // Message data: opcode 1, subscription id (u32 LE), log time (u64 LE), JSON.
    let mut cycles = Vec::new();
    let end = Instant::now() + Duration::from_secs(20);
    while cycles.len() < 200 && Instant::now() < end {
        let Message::Binary(b) = ws.read().expect("message data") else {
            continue;
        };
        assert_eq!(b[0], 1, "message data opcode");
        assert_eq!(u32::from_le_bytes(b[1..5].try_into().unwrap()), 7);
        let log_time_ns = u64::from_le_bytes(b[5..13].try_into().unwrap());
        assert!(log_time_ns > 1_700_000_000_000_000_000, "wall-clock stamp");
        let m: serde_json::Value = serde_json::from_slice(&b[13..]).unwrap();
        let c = m["cycle"].as_u64().unwrap();
        let axes = m["axes"].as_array().unwrap();
        assert_eq!(axes.len(), 2);
        for (k, a) in axes.iter().enumerate() {
            let expected = sample(c).axes[k];
            assert_eq!(a["position_rad"].as_f64(), Some(expected.position_rad));
            assert_eq!(a["rtob_nm"].as_f64(), Some(expected.rtob_nm));
        }
        assert_eq!(m["mode_name"], "hold");
        cycles.push(c);
    }
    assert_eq!(cycles.len(), 200, "messages received in 20 s");
    assert!(
        cycles.windows(2).all(|w| w[1] == w[0] + 1),
        "consecutive cycles (a client that keeps up loses nothing): {cycles:?}"
    );
    let _ = ws.close(None);
    stop.store(true, Ordering::Relaxed);
    publisher.join().unwrap();
}
