//! Several buses: `[[bus]]`, each axis's `bus`, ids and loads per bus, the clutch
//! pedal's bus, and the receive filters of each SocketCAN interface.

use super::tests_support::{assert_error, base_with, edit};
use super::{BusKind, Config, ConfigError};

const ONE_BUS: &str = "[bus]\nkind = \"sim\"\nbus-load-warn = 0.8\n";
const TWO_BUSES: &str = "[[bus]]\nname = \"left\"\nkind = \"sim\"\ninterface = \"can0\"\n\
     bus-load-warn = 0.8\n\n[[bus]]\nname = \"right\"\nkind = \"sim\"\ninterface = \"can1\"\n\
     bus-load-warn = 0.8\n";

/// [`super::tests_support::BASE`] on two buses: master on "left", slave on "right",
/// both node 1; then `edits`.
fn two_buses(edits: &[(&str, &str)]) -> String {
    let mut text = base_with(&[
        (ONE_BUS, TWO_BUSES),
        ("name = \"master\"\n", "name = \"master\"\nbus = \"left\"\n"),
        ("name = \"slave\"\n", "name = \"slave\"\nbus = \"right\"\n"),
        ("node-id = 2\n", "node-id = 1\n"),
    ]);
    for (from, to) in edits {
        text = edit(&text, from, to);
    }
    text
}

fn load(text: &str) -> Result<Config, ConfigError> {
    Config::from_toml_str(text)
}

#[test]
fn axes_name_their_bus_and_each_bus_has_its_own_ids_and_load() {
    let c = load(&two_buses(&[])).unwrap();
    let names: Vec<_> = c
        .bus
        .interfaces
        .iter()
        .map(|b| (b.name.as_str(), b.key.as_str()))
        .collect();
    assert_eq!(names, [("left", "bus[0]"), ("right", "bus[1]")]);
    assert_eq!((c.axes[0].bus, c.axes[1].bus), (0, 1));
    // Node 1 on both: different buses never meet. Each bus carries its own SYNC and one
    // axis's standard PDOs: 55 + 325 = 380 worst-case bits (both on one bus: 705).
    let bits: Vec<u32> = c.bus_load.iter().map(|l| l.bits_per_cycle).collect();
    assert_eq!(bits, [380, 380]);
    let one = Config::from_toml_str(&base_with(&[])).unwrap();
    assert_eq!(one.bus_load[0].bits_per_cycle, 705);
    let report = super::report::report(&c);
    assert!(
        report.contains("bus[1] \"right\": sim can1 at 1000000 bit/s, 1 axes, load 38 %"),
        "{report}"
    );
    assert!(
        report.contains("axis[1] \"slave\": cia402 node 1 on bus \"right\""),
        "{report}"
    );
}

#[test]
fn an_axis_without_its_bus_or_with_an_unknown_one_is_refused_naming_the_choices() {
    let e = load(&two_buses(&[("bus = \"right\"\n", "")])).unwrap_err();
    assert_error(
        &e,
        "axis[1].bus",
        &["required with several [[bus]]", "\"left\", \"right\""],
    );
    let e = load(&two_buses(&[("bus = \"right\"\n", "bus = \"rigth\"\n")])).unwrap_err();
    assert_error(
        &e,
        "axis[1].bus",
        &["\"rigth\" is no [[bus]] name", "\"left\", \"right\""],
    );
    // The same node id on one bus is still refused.
    let e = load(&two_buses(&[("bus = \"right\"\n", "bus = \"left\"\n")])).unwrap_err();
    assert_error(&e, "axis[1].node-id", &["also the node id of axis[0]"]);
}

#[test]
fn shared_settings_must_agree_and_names_and_interfaces_are_unique() {
    let e = load(&two_buses(&[(
        "name = \"right\"\nkind = \"sim\"\n",
        "name = \"right\"\nkind = \"socketcan\"\n",
    )]))
    .unwrap_err();
    assert_error(
        &e,
        "bus[1].kind",
        &["differs from bus[0].kind", "same kind"],
    );
    let e = load(&two_buses(&[(
        "name = \"right\"\nkind = \"sim\"\n",
        "name = \"right\"\nkind = \"sim\"\nsim-mode = \"lockstep\"\n",
    )]))
    .unwrap_err();
    assert_error(&e, "bus[1].sim-mode", &["differs from bus[0].sim-mode"]);
    let e = load(&two_buses(&[(
        "interface = \"can1\"",
        "interface = \"can0\"",
    )]))
    .unwrap_err();
    assert_error(
        &e,
        "bus[1].interface",
        &["\"can0\" is also the interface of bus[0]"],
    );
    let e = load(&two_buses(&[(
        "name = \"right\"\nkind",
        "name = \"left\"\nkind",
    )]))
    .unwrap_err();
    assert_error(&e, "bus[1].name", &["also the name of bus[0]"]);
    // Errors inside an entry name it, with its line.
    let e = load(&two_buses(&[(
        "interface = \"can1\"",
        "interface = \"can1\"\nbitrate = 5",
    )]))
    .unwrap_err();
    assert_error(&e, "bus[1].bitrate", &["125000"]);
    assert!(e.line.is_some(), "{e}");
    let e = load(&two_buses(&[(
        "interface = \"can1\"",
        "interface = \"can1\"\nbitrat = 5",
    )]))
    .unwrap_err();
    assert!(e.to_string().contains("bitrat"), "{e}");
}

#[test]
fn a_bus_that_cannot_carry_its_axes_is_named_in_the_refusal() {
    // 125 kbit/s on "right": its one axis's 380 bits do not fit 125 bits per cycle.
    let text = two_buses(&[(
        "name = \"right\"\nkind = \"sim\"\n",
        "name = \"right\"\nkind = \"sim\"\nbitrate = 125_000\n",
    )]);
    let e = load(&text).unwrap_err();
    assert_error(&e, "bus[1].bitrate", &["on bus \"right\""]);
}

#[test]
fn the_pedal_is_on_its_bus_and_collides_only_with_that_bus_s_ids() {
    // 0x181 is node 1's TPDO1 on both buses.
    let pedal = |bus: &str| {
        format!(
            "\n[clutch]\npedal = {{ {bus}can-id = 0x181, byte = 0, bit = 0, timeout-ms = 100.0 }}\n"
        )
    };
    let e = load(&(two_buses(&[]) + &pedal(""))).unwrap_err();
    assert_error(&e, "clutch.pedal.bus", &["required with several [[bus]]"]);
    let e = load(&(two_buses(&[]) + &pedal("bus = \"right\", "))).unwrap_err();
    assert_error(&e, "clutch.pedal.can-id", &["axis[1]"]);
    // On a bus of its own it is fine.
    let three = two_buses(&[(
        "[[axis]]\nname = \"master\"",
        "[[bus]]\nname = \"io\"\nkind = \"sim\"\ninterface = \"can2\"\n\n[[axis]]\nname = \"master\"",
    )]);
    let c = load(&(three + &pedal("bus = \"io\", "))).unwrap();
    assert_eq!(c.clutch.pedal_bus, 2);
    assert_eq!(
        c.bus_load[2].bits_per_cycle, 0,
        "no axes on the pedal's bus"
    );
}

#[test]
fn each_socketcan_interface_filters_its_own_axes_and_the_pedal() {
    let text = two_buses(&[
        ("name = \"left\"\nkind = \"sim\"", "name = \"left\"\nkind = \"socketcan\""),
        ("name = \"right\"\nkind = \"sim\"", "name = \"right\"\nkind = \"socketcan\""),
    ]) + "\n[clutch]\npedal = { bus = \"left\", can-id = 0x18A, byte = 0, bit = 0, timeout-ms = 100.0 }\n";
    let c = load(&text).unwrap();
    assert_eq!(c.bus.kind, BusKind::Socketcan);
    let sc = c.socketcan_configs();
    let got: Vec<(&str, Vec<u32>)> = sc
        .iter()
        .map(|s| (s.interface.as_str(), s.receive_ids.clone()))
        .collect();
    // Node 1's TPDO1/2, EMCY, heartbeat and SDO replies on each; the pedal on "left" only.
    assert_eq!(
        got,
        [
            ("can0", vec![0x081, 0x181, 0x18A, 0x281, 0x581, 0x701]),
            ("can1", vec![0x081, 0x181, 0x281, 0x581, 0x701]),
        ]
    );
}
