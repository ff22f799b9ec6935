//! Giving freed heap memory back to the system.
//!
//! glibc's allocator keeps what a process frees in its per-thread arenas for reuse, and a
//! node whose threads allocate and free at a high rate (Zenoh's receive tasks, the recorder)
//! sees its resident set creep up while its live heap stays flat: in a 5-robot 1 kHz run the
//! coordinator's live heap stayed at ~14 MiB (heaptrack) while its anonymous resident memory
//! grew ~1.6 MiB a minute (docs/fleet-scale.md). [`release_free_memory`] asks the allocator to
//! return the free pages of every arena (`malloc_trim(0)`), which bounds the resident set by
//! the live heap; it walks the arenas, so it belongs on a thread off the loop, every few
//! seconds, not on a hot path.

/// Returns the allocator's free memory to the system (glibc `malloc_trim(0)`; a no-op on
/// other C libraries, whose allocators decide for themselves). True when memory was released.
pub fn release_free_memory() -> bool {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    {
        // SAFETY: malloc_trim takes no pointers and may be called from any thread.
        unsafe { libc::malloc_trim(0) == 1 }
    }
    #[cfg(not(all(target_os = "linux", target_env = "gnu")))]
    {
        false
    }
}

/// How often [`start_trimming`]'s thread trims.
pub const TRIM_EVERY: std::time::Duration = std::time::Duration::from_secs(10);

/// Starts, once per process, a thread that calls [`release_free_memory`] every
/// [`TRIM_EVERY`] for the rest of the process's life (later calls do nothing).
pub fn start_trimming() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        let spawned = std::thread::Builder::new()
            .name("malloc-trim".into())
            .spawn(|| loop {
                std::thread::sleep(TRIM_EVERY);
                release_free_memory();
            });
        if let Err(e) = spawned {
            tracing::warn!(error = %e, "no memory-trimming thread: resident memory may creep");
        }
    });
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Resident anonymous memory of this process (KiB), from /proc.
    fn rss_anon_kib() -> Option<u64> {
        let s = std::fs::read_to_string("/proc/self/status").ok()?;
        let line = s.lines().find(|l| l.starts_with("RssAnon:"))?;
        line.split_whitespace().nth(1)?.parse().ok()
    }

    #[test]
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    fn freed_memory_of_another_threads_arena_is_returned() {
        // a worker thread fills its arena with 40 MB of small blocks and frees all but one in
        // 4000, which pins the arena's top: glibc keeps the freed pages in between (its own
        // trimming only gives back the top); malloc_trim returns them
        let kept = std::thread::spawn(|| {
            let mut blocks: Vec<Vec<u8>> = (0..40_000).map(|i| vec![i as u8; 1000]).collect();
            let mut i = 0;
            blocks.retain(|_| {
                i += 1;
                i % 4000 == 0
            });
            blocks
        })
        .join()
        .expect("worker");
        assert_eq!(kept.len(), 10);
        let before = rss_anon_kib().expect("/proc/self/status");
        assert!(release_free_memory(), "malloc_trim released nothing");
        let after = rss_anon_kib().expect("/proc/self/status");
        assert!(
            after + 10_000 < before,
            "RssAnon {before} KiB before the trim, {after} KiB after"
        );
    }
}
