//! Helpers shared by the integration tests: a watchdog so a hang fails the
//! test instead of blocking it, and a panic hook that keeps the intentional
//! panics of the panic tests out of the output.

#![allow(dead_code)]

use std::sync::mpsc;
use std::sync::Once;
use std::time::Duration;

/// The text every intentional panic of the tests contains.
pub const INTENTIONAL: &str = "intentional test panic";

/// Runs `body` on its own thread and fails the test if it does not finish
/// within `limit` (a hang: a lost wake-up or a deadlock; under Miri, which
/// interprets every step, 30 times `limit`). A panic in `body` is
/// re-raised here.
pub fn within<R: Send + 'static>(limit: Duration, body: impl FnOnce() -> R + Send + 'static) -> R {
    let limit = if cfg!(miri) { limit * 30 } else { limit };
    let (done, finished) = mpsc::channel();
    let handle = std::thread::Builder::new()
        .name("test-body".into())
        .spawn(move || {
            let result = body();
            let _ = done.send(());
            result
        })
        .expect("spawn the test body");
    match finished.recv_timeout(limit) {
        Ok(()) | Err(mpsc::RecvTimeoutError::Disconnected) => match handle.join() {
            Ok(result) => result,
            Err(payload) => std::panic::resume_unwind(payload),
        },
        Err(mpsc::RecvTimeoutError::Timeout) => {
            panic!("the test did not finish within {limit:?}: a phase hangs")
        }
    }
}

/// Silences panics whose message contains [`INTENTIONAL`]; others are
/// reported by the default hook.
pub fn quiet_intentional_panics() {
    static INSTALL: Once = Once::new();
    INSTALL.call_once(|| {
        let default = std::panic::take_hook();
        std::panic::set_hook(Box::new(move |info| {
            let payload = info.payload();
            let message = payload
                .downcast_ref::<&str>()
                .copied()
                .or_else(|| payload.downcast_ref::<String>().map(String::as_str))
                .unwrap_or("");
            if !message.contains(INTENTIONAL) {
                default(info);
            }
        }));
    });
}

/// The message of a caught panic payload.
pub fn panic_message(payload: &(dyn std::any::Any + Send)) -> String {
    payload
        .downcast_ref::<&str>()
        .map(|s| s.to_string())
        .or_else(|| payload.downcast_ref::<String>().cloned())
        .unwrap_or_default()
}

/// A small deterministic random generator (xorshift64*), so the tests need no
/// dependency and every failure replays.
#[derive(Clone, Debug)]
pub struct Rng(u64);

impl Rng {
    /// A generator from a seed (any value).
    pub fn new(seed: u64) -> Self {
        Rng(seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1)
    }

    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_F491_4F6C_DD1D)
    }

    /// A value in `0..bound` (`bound > 0`).
    pub fn below(&mut self, bound: u64) -> u64 {
        self.next_u64() % bound
    }
}
