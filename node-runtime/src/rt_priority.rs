//! Real-time scheduling for the nodes of a 1 kHz loop: `--rt-priority P` puts every thread of
//! the process (the tick thread, Zenoh's receive and transmit threads, the runtime's workers)
//! under `SCHED_FIFO` at priority P, as libfranka and ros2_control run their control loops, so
//! the recorder, the monitors and anything else on the machine cannot delay a state or a
//! command. Threads created later inherit the policy from their creator.
//!
//! Needs `CAP_SYS_NICE` or an `RLIMIT_RTPRIO` of at least P (`ulimit -r`, or
//! `LimitRTPRIO=` in a systemd unit). Linux's default real-time throttling (95 % of each
//! second) still bounds what a runaway loop can take.

/// Why real-time scheduling could not be set.
#[derive(Debug, thiserror::Error)]
pub enum RtPriorityError {
    /// Outside SCHED_FIFO's 1..=99.
    #[error("--rt-priority {0}: must be 1..=99")]
    Range(i32),
    /// The kernel refused (no privilege), naming the thread.
    #[error(
        "--rt-priority {prio}: SCHED_FIFO refused for thread {tid}: {source} \
         (needs CAP_SYS_NICE or `ulimit -r` >= {prio})"
    )]
    Refused {
        /// The priority asked for.
        prio: i32,
        /// The thread.
        tid: i32,
        /// The OS error.
        source: std::io::Error,
    },
    /// `/proc/self/task` unreadable.
    #[error("--rt-priority: listing /proc/self/task: {0}")]
    Proc(std::io::Error),
}

/// Puts every current thread of this process under `SCHED_FIFO` at `prio`; returns how many.
pub fn set_all_threads_fifo(prio: i32) -> Result<usize, RtPriorityError> {
    if !(1..=99).contains(&prio) {
        return Err(RtPriorityError::Range(prio));
    }
    let mut n = 0;
    for tid in thread_ids().map_err(RtPriorityError::Proc)? {
        if set_thread_fifo(tid, prio)? {
            n += 1;
        }
    }
    Ok(n)
}

/// The ids of this process's threads now (`/proc/self/task`).
pub(crate) fn thread_ids() -> std::io::Result<Vec<i32>> {
    Ok(std::fs::read_dir("/proc/self/task")?
        .filter_map(|e| e.ok()?.file_name().to_str()?.parse::<i32>().ok())
        .collect())
}

/// Puts thread `tid` (0 = the calling one) under `SCHED_FIFO` at `prio`; `false` when the
/// thread has exited meanwhile.
pub fn set_thread_fifo(tid: i32, prio: i32) -> Result<bool, RtPriorityError> {
    if !(1..=99).contains(&prio) {
        return Err(RtPriorityError::Range(prio));
    }
    let param = libc::sched_param {
        sched_priority: prio,
    };
    // SAFETY: sched_setscheduler only reads `param`.
    let rc = unsafe { libc::sched_setscheduler(tid, libc::SCHED_FIFO, &param) };
    if rc == 0 {
        return Ok(true);
    }
    let source = std::io::Error::last_os_error();
    if source.raw_os_error() == Some(libc::ESRCH) {
        return Ok(false);
    }
    Err(RtPriorityError::Refused { prio, tid, source })
}

/// Puts this process's threads named with one of `prefixes` (their `comm`, e.g. Zenoh's
/// `rx-0`, `tx-0`) under `SCHED_FIFO` at `prio`, the others untouched; returns how many.
pub fn set_named_threads_fifo(prefixes: &[&str], prio: i32) -> Result<usize, RtPriorityError> {
    if !(1..=99).contains(&prio) {
        return Err(RtPriorityError::Range(prio));
    }
    let mut n = 0;
    for tid in thread_ids().map_err(RtPriorityError::Proc)? {
        let Ok(name) = std::fs::read_to_string(format!("/proc/self/task/{tid}/comm")) else {
            continue; // exited meanwhile
        };
        if prefixes.iter().any(|p| name.trim_end().starts_with(p)) && set_thread_fifo(tid, prio)? {
            n += 1;
        }
    }
    Ok(n)
}

/// The threads that carry a loop's messages: Zenoh's receive runtime (where a subscriber's
/// callback runs: the controller's law, the plant's command hand-off) and its transmit
/// runtime (which writes the sockets).
pub const LOOP_THREADS: [&str; 2] = ["rx-", "tx-"];

/// The priority `coordinator run` gives the [`LOOP_THREADS`] of the nodes it places on the
/// loop's CPU (`--loop-priority`): below plant-sim's tick thread (80), above the rest.
pub const LOOP_PRIORITY: i32 = 60;

/// This thread's scheduling policy (`libc::SCHED_*`).
pub fn current_policy() -> i32 {
    // SAFETY: no arguments beyond the calling thread.
    unsafe { libc::sched_getscheduler(0) }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn out_of_range_priorities_are_refused_before_touching_any_thread() {
        for p in [0, 100, -1] {
            assert!(matches!(set_all_threads_fifo(p), Err(RtPriorityError::Range(q)) if q == p));
        }
        assert_ne!(current_policy(), libc::SCHED_FIFO);
    }

    #[test]
    fn only_the_named_threads_change_policy() {
        let (tx, rx) = std::sync::mpsc::channel::<()>();
        let (ready_tx, ready_rx) = std::sync::mpsc::channel::<()>();
        let named = std::thread::Builder::new()
            .name("rx-test-loop".into())
            .spawn(move || {
                // the thread names itself once it runs: say so, then wait
                let _ = ready_tx.send(());
                let _ = rx.recv();
                current_policy()
            })
            .expect("named thread");
        ready_rx.recv().expect("the named thread runs");
        match set_named_threads_fifo(&["rx-test-"], 10) {
            Ok(n) => {
                assert_eq!(n, 1, "one thread of this process has that name");
                let _ = tx.send(());
                assert_eq!(named.join().ok(), Some(libc::SCHED_FIFO));
                assert_ne!(
                    current_policy(),
                    libc::SCHED_FIFO,
                    "this thread is not named so"
                );
            }
            Err(e) => {
                let _ = tx.send(());
                let _ = named.join();
                assert!(e.to_string().contains("CAP_SYS_NICE"), "{e}");
            }
        }
    }

    #[test]
    fn a_fifo_thread_passes_its_policy_on_and_a_refusal_names_the_limit() {
        // on a thread of its own, so no other test's thread changes policy
        let (own, child) = std::thread::spawn(|| match set_thread_fifo(0, 10) {
            Ok(applied) => {
                assert!(applied);
                let child = std::thread::spawn(current_policy).join().ok();
                (Some(current_policy()), child)
            }
            Err(e) => {
                assert!(e.to_string().contains("CAP_SYS_NICE"), "{e}");
                (None, None)
            }
        })
        .join()
        .expect("test thread");
        if let Some(own) = own {
            assert_eq!(own, libc::SCHED_FIFO);
            assert_eq!(
                child,
                Some(libc::SCHED_FIFO),
                "threads it creates inherit it"
            );
        }
        assert_ne!(
            current_policy(),
            libc::SCHED_FIFO,
            "the test's own thread is untouched"
        );
    }
}
