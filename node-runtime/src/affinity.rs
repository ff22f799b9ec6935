//! CPU affinity for the nodes of a loop: `--cpus 1` keeps every thread of a node (the tick
//! thread, Zenoh's threads, the runtime's workers) on the CPUs listed, and threads created
//! later inherit it from their creator. A separate-process loop is a strict sequence — state
//! out, law, command back — so its two processes lose nothing by sharing a CPU, and they gain
//! the wake-ups: each hop wakes a thread, and on a virtual machine a wake-up on another, idle
//! vCPU costs an inter-processor interrupt and that vCPU's exit from idle. `coordinator run`
//! does this in realtime when some robot has a controller process (`--pin`): the loop's nodes
//! on one CPU, the coordinator on the others (docs/realtime.md has the figures).

/// Why an affinity could not be set.
#[derive(Debug, thiserror::Error)]
pub enum AffinityError {
    /// No CPU listed.
    #[error("--cpus: no CPU listed")]
    Empty,
    /// A CPU this process may not run on (offline, or outside its cgroup's set).
    #[error("--cpus: CPU {cpu} is not among the CPUs this process may use ({allowed:?})")]
    NotAllowed {
        /// The CPU asked for.
        cpu: usize,
        /// The CPUs allowed.
        allowed: Vec<usize>,
    },
    /// The kernel refused, naming the thread.
    #[error("--cpus: sched_setaffinity refused for thread {tid}: {source}")]
    Refused {
        /// The thread.
        tid: i32,
        /// The OS error.
        source: std::io::Error,
    },
    /// `/proc/self/task` unreadable.
    #[error("--cpus: listing /proc/self/task: {0}")]
    Proc(std::io::Error),
}

/// The CPUs the calling thread may run on, ascending.
pub fn allowed_cpus() -> Vec<usize> {
    // SAFETY: a zeroed cpu_set_t is a valid empty set; sched_getaffinity writes into it.
    let mut set: libc::cpu_set_t = unsafe { std::mem::zeroed() };
    // SAFETY: the size passed is the set's own.
    let rc =
        unsafe { libc::sched_getaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &mut set) };
    if rc != 0 {
        return Vec::new();
    }
    (0..libc::CPU_SETSIZE as usize)
        // SAFETY: i < CPU_SETSIZE.
        .filter(|&i| unsafe { libc::CPU_ISSET(i, &set) })
        .collect()
}

/// The placement of a loop beside its monitor: (the last CPU this process may use, for the
/// loop's processes; the others, for the coordinator), or none on a single CPU.
pub fn loop_and_rest() -> Option<(usize, Vec<usize>)> {
    let mut cpus = allowed_cpus();
    let last = cpus.pop()?;
    (!cpus.is_empty()).then_some((last, cpus))
}

/// Keeps every current thread of this process on `cpus`; returns how many threads.
pub fn pin_all_threads(cpus: &[usize]) -> Result<usize, AffinityError> {
    let set = cpu_set(cpus)?;
    let mut n = 0;
    for tid in crate::rt_priority::thread_ids().map_err(AffinityError::Proc)? {
        if pin(tid, &set)? {
            n += 1;
        }
    }
    Ok(n)
}

/// Keeps the calling thread on `cpus`.
pub fn pin_this_thread(cpus: &[usize]) -> Result<(), AffinityError> {
    pin(0, &cpu_set(cpus)?).map(|_| ())
}

fn cpu_set(cpus: &[usize]) -> Result<libc::cpu_set_t, AffinityError> {
    if cpus.is_empty() {
        return Err(AffinityError::Empty);
    }
    let allowed = allowed_cpus();
    // SAFETY: a zeroed cpu_set_t is a valid empty set.
    let mut set: libc::cpu_set_t = unsafe { std::mem::zeroed() };
    for &cpu in cpus {
        if !allowed.contains(&cpu) {
            return Err(AffinityError::NotAllowed {
                cpu,
                allowed: allowed.clone(),
            });
        }
        // SAFETY: cpu is in `allowed`, so below CPU_SETSIZE.
        unsafe { libc::CPU_SET(cpu, &mut set) };
    }
    Ok(set)
}

/// `false` when the thread has exited meanwhile.
fn pin(tid: i32, set: &libc::cpu_set_t) -> Result<bool, AffinityError> {
    // SAFETY: sched_setaffinity only reads the set, of the size passed.
    let rc = unsafe { libc::sched_setaffinity(tid, std::mem::size_of::<libc::cpu_set_t>(), set) };
    if rc == 0 {
        return Ok(true);
    }
    let source = std::io::Error::last_os_error();
    if source.raw_os_error() == Some(libc::ESRCH) {
        return Ok(false);
    }
    Err(AffinityError::Refused { tid, source })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_pinned_thread_runs_where_it_was_put_and_passes_it_on() {
        let allowed = allowed_cpus();
        assert!(!allowed.is_empty());
        let last = *allowed.last().unwrap();
        let (own, child, ran_on) = std::thread::spawn(move || {
            pin_this_thread(&[last]).expect("an allowed CPU");
            // SAFETY: no arguments.
            let ran_on = unsafe { libc::sched_getcpu() };
            let child = std::thread::spawn(allowed_cpus).join().unwrap();
            (allowed_cpus(), child, ran_on)
        })
        .join()
        .unwrap();
        assert_eq!(own, [last]);
        assert_eq!(child, [last], "threads it creates inherit it");
        assert_eq!(ran_on, last as i32);
        assert_eq!(
            allowed_cpus(),
            allowed,
            "the test's own thread is untouched"
        );
    }

    #[test]
    fn a_cpu_outside_the_allowed_set_is_refused_by_name() {
        let e = pin_this_thread(&[100_000]).unwrap_err();
        assert!(e.to_string().contains("CPU 100000"), "{e}");
        assert!(matches!(pin_this_thread(&[]), Err(AffinityError::Empty)));
    }
}
