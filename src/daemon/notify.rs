//! systemd notification (`Type=notify`, `WatchdogSec`) through the `sd-notify` crate:
//! READY once the loop runs, WATCHDOG keep-alives while it keeps cycling, STOPPING at
//! shutdown. Without `$NOTIFY_SOCKET` every call does nothing.

use sd_notify::NotifyState;

/// The service manager's side, as the environment describes it at start.
pub struct Notifier {
    /// `$WATCHDOG_USEC` when the watchdog is for this process.
    pub watchdog_usec: Option<u64>,
}

impl Notifier {
    pub fn from_env() -> Self {
        let mut usec = 0;
        let enabled = sd_notify::watchdog_enabled(false, &mut usec);
        Self {
            watchdog_usec: (enabled && usec > 0).then_some(usec),
        }
    }

    /// Start-up is finished; `status` is what `systemctl status` shows.
    pub fn ready(&self, status: &str) {
        let _ = sd_notify::notify(false, &[NotifyState::Ready, NotifyState::Status(status)]);
    }

    /// The keep-alive.
    pub fn watchdog(&self) {
        let _ = sd_notify::notify(false, &[NotifyState::Watchdog]);
    }

    /// Shutdown has begun.
    pub fn stopping(&self) {
        let _ = sd_notify::notify(false, &[NotifyState::Stopping]);
    }
}
