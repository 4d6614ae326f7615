//! A watchdog that interrupts Z3 at a deadline: it calls `Z3_interrupt` on
//! the call's context from another thread when the deadline passes, which
//! makes the call return `unknown` ("canceled"). It replaces Z3's own
//! `timeout` parameter, whose timer has been seen to run past its limit and,
//! with several solvers in several threads, to deadlock.

use std::collections::BTreeMap;
use std::sync::{Condvar, Mutex, OnceLock};
use std::time::Instant;

/// A registered solver call: its context and deadline.
struct Watched {
    /// The `Z3_context` pointer (valid while the call is registered: the
    /// context outlives the call, and removal happens under the lock).
    context: usize,
    deadline: Instant,
}

#[derive(Default)]
struct Registry {
    next: u64,
    calls: BTreeMap<u64, Watched>,
}

struct Watchdog {
    registry: Mutex<Registry>,
    wake: Condvar,
}

fn watchdog() -> &'static Watchdog {
    static DOG: OnceLock<&'static Watchdog> = OnceLock::new();
    DOG.get_or_init(|| {
        let dog: &'static Watchdog = Box::leak(Box::new(Watchdog {
            registry: Mutex::new(Registry::default()),
            wake: Condvar::new(),
        }));
        // If the thread cannot start, Z3's own timeout still applies.
        let _ = std::thread::Builder::new()
            .name("z3-watchdog".into())
            .spawn(move || dog.run());
        dog
    })
}

impl Watchdog {
    fn run(&self) {
        let mut reg = self
            .registry
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner);
        loop {
            let now = Instant::now();
            // Interrupt every call past its deadline (under the lock, so
            // that a call cannot finish and drop out meanwhile).
            let due: Vec<u64> = reg
                .calls
                .iter()
                .filter(|(_, w)| w.deadline <= now)
                .map(|(k, _)| *k)
                .collect();
            for k in due {
                if let Some(w) = reg.calls.remove(&k)
                    && let Some(ctx) = std::ptr::NonNull::new(w.context as *mut _)
                {
                    // SAFETY: the context is alive while its call is
                    // registered, and the entry was removed under the lock.
                    unsafe { z3_sys::Z3_interrupt(ctx) };
                }
            }
            let next = reg.calls.values().map(|w| w.deadline).min();
            reg = match next {
                Some(d) => {
                    self.wake
                        .wait_timeout(reg, d.saturating_duration_since(Instant::now()))
                        .unwrap_or_else(std::sync::PoisonError::into_inner)
                        .0
                }
                None => self
                    .wake
                    .wait(reg)
                    .unwrap_or_else(std::sync::PoisonError::into_inner),
            };
        }
    }
}

/// A solver call under watch; dropping it (when the call returns) ends the
/// watch.
pub struct Watch {
    key: u64,
}

/// Watches a call on the Z3 context `context` (`Context::get_z3_context`)
/// until `deadline`.
pub fn watch(context: std::ptr::NonNull<z3_sys::_Z3_context>, deadline: Instant) -> Watch {
    let dog = watchdog();
    let mut reg = dog
        .registry
        .lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner);
    reg.next += 1;
    let key = reg.next;
    reg.calls.insert(
        key,
        Watched {
            context: context.as_ptr() as usize,
            deadline,
        },
    );
    dog.wake.notify_one();
    Watch { key }
}

impl Drop for Watch {
    fn drop(&mut self) {
        let dog = watchdog();
        dog.registry
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner)
            .calls
            .remove(&self.key);
    }
}
