//! `[clutch]`: the clutch pedal as one bit of a CAN frame (`pedal = { ... }`).

use super::axis::AxisSettings;
use super::bus::BusSettings;
use super::check::{int, join, real, required, Result};
use super::raw::RawClutch;
use super::ConfigError;
use crate::control::PedalInput;
use std::ops::Bound;

/// `[clutch]`, validated.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ClutchSettings {
    /// The pedal's frame and bit; None: the clutch only through `rtobctl clutch`.
    pub pedal: Option<PedalInput>,
    /// The bus its frames come on (`pedal.bus`; the only bus when left out).
    pub pedal_bus: usize,
}

/// `[clutch]` of a configuration whose axes are `axes`: the pedal's id must not be one a
/// drive on its bus answers on (its frames would be taken for the drive's).
pub fn clutch(
    raw: &RawClutch,
    buses: &BusSettings,
    axes: &[AxisSettings],
) -> Result<ClutchSettings> {
    let Some(p) = &raw.pedal else {
        return Ok(ClutchSettings::default());
    };
    let k = |key: &str| join("clutch.pedal", key);
    let pedal_bus = buses.resolve(&k("bus"), p.bus.as_deref())?;
    let can_id = int(
        &k("can-id"),
        required(
            &k("can-id"),
            p.can_id,
            "the 11-bit id of the frame carrying the pedal, e.g. 0x18A (TPDO1 of a CiA 401 I/O module at node 10)",
        )?,
        0,
        0x7FF,
        "use the pedal module's 11-bit frame id",
    )? as u16;
    let byte = int(
        &k("byte"),
        required(
            &k("byte"),
            p.byte,
            "the data byte holding the pedal's bit, 0..=7",
        )?,
        0,
        7,
        "count data bytes from 0",
    )? as u8;
    let bit = int(
        &k("bit"),
        required(
            &k("bit"),
            p.bit,
            "the pedal's bit in that byte, 0 (least significant) ..= 7",
        )?,
        0,
        7,
        "count bits from 0, the least significant",
    )? as u8;
    let pressed_when = int(
        &k("pressed-when"),
        p.pressed_when.unwrap_or(1),
        0,
        1,
        "1 if the bit reads 1 while the pedal is pressed (a normally open contact), 0 if it reads 0",
    )?;
    let timeout_ms = real(
        &k("timeout-ms"),
        required(
            &k("timeout-ms"),
            p.timeout_ms,
            "the longest gap between two of the pedal's frames, ms, e.g. 3 x its module's event timer",
        )?,
        Bound::Excluded(0.0),
        Bound::Included(10_000.0),
        "ms",
        "give the longest accepted gap between two pedal frames (a pedal silent for seconds is broken)",
    )?;
    for (i, a) in axes.iter().enumerate().filter(|(_, a)| a.bus == pedal_bus) {
        if super::bus_load::rx_ids(a).contains(&can_id) {
            return Err(ConfigError::new(
                k("can-id"),
                format!(
                    "{can_id:#x} is an id axis[{i}] ({:?}) answers on; give the pedal module a \
                     node id no drive uses",
                    a.name
                ),
            ));
        }
    }
    Ok(ClutchSettings {
        pedal: Some(PedalInput {
            can_id,
            byte,
            bit,
            pressed_when_set: pressed_when == 1,
            timeout_ns: (timeout_ms * 1e6).round() as u64,
        }),
        pedal_bus,
    })
}
