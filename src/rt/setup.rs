//! Real-time set-up of the process and of the rt thread: heap tuning (mallopt), locked memory
//! (mlockall), `/dev/cpu_dma_latency` held at 0, and for the rt thread itself SCHED_FIFO,
//! CPU affinity, blocked termination signals and a prefaulted stack.
//!
//! Everything here runs once at start-up, before the loop; none of it is called per tick.
//! Each step that fails returns an [`RtSetupError`] (one per cause, with the errno), which the
//! command line reports once, in one line, and then either refuses to run (`rt.required`) or
//! continues best-effort. Nothing here prints.
//!
//! nix 0.32 has no `sched_setscheduler`: SCHED_FIFO is set per thread with
//! `libc::pthread_setschedparam` (architecture.md §2).

use std::fs::File;
use std::io::Write;

use nix::errno::Errno;
use nix::sched::{CpuSet, sched_getaffinity, sched_setaffinity};
use nix::sys::mman::{MlockAllFlags, mlockall};
use nix::sys::resource::{RLIM_INFINITY, Resource, getrlimit};
use nix::sys::signal::{SigSet, Signal};
use nix::unistd::Pid;

/// The PM QoS device whose open file descriptor, holding 0, keeps CPUs out of deep idle states
/// (what cyclictest does by default).
pub const DMA_LATENCY_PATH: &str = "/dev/cpu_dma_latency";

/// Stack the rt thread gets beyond the prefaulted `rt.stack_kb` [KiB]: the frames above the
/// prefault point (thread start-up, the loop's own frame) live here.
pub const STACK_MARGIN_KB: usize = 256;

/// Linux capability numbers (include/uapi/linux/capability.h).
const CAP_IPC_LOCK: u32 = 14;
const CAP_SYS_NICE: u32 = 23;

/// Why a real-time property could not be had.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum RtSetupError {
    /// SCHED_FIFO at `rt.priority` was refused.
    #[error(
        "cannot run the loop at SCHED_FIFO priority {priority} ({errno}; needs CAP_SYS_NICE or RLIMIT_RTPRIO >= {priority}, e.g. LimitRTPRIO= in the service unit)"
    )]
    Priority {
        /// The priority asked for.
        priority: u8,
        /// Why.
        errno: Errno,
    },
    /// The rt thread could not be pinned to `rt.cpu`.
    #[error("cannot pin the loop to CPU {cpu} ({reason})")]
    Affinity {
        /// The core asked for.
        cpu: usize,
        /// Why.
        reason: AffinityFailure,
    },
    /// Memory could not be locked.
    #[error("cannot lock memory ({reason})")]
    MemLock {
        /// Why.
        reason: MemLockFailure,
    },
    /// `/dev/cpu_dma_latency` could not be held at 0.
    #[error(
        "cannot hold /dev/cpu_dma_latency at 0 ({errno}); deep CPU idle states will add wake-up latency"
    )]
    DmaLatency {
        /// Why.
        errno: Errno,
    },
}

impl RtSetupError {
    /// True for the properties `rt.required = true` insists on (priority, affinity, locked
    /// memory). The DMA latency request only improves latency and never refuses a session.
    #[must_use]
    pub fn is_required(&self) -> bool {
        !matches!(self, RtSetupError::DmaLatency { .. })
    }
}

/// Why pinning failed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum AffinityFailure {
    /// The core is not among those this process may run on.
    #[error("not among the CPUs this process may use; the highest allowed is {highest_allowed}")]
    NotAllowed {
        /// Highest allowed core.
        highest_allowed: usize,
    },
    /// The kernel refused.
    #[error("{0}")]
    Errno(Errno),
}

/// Why locking memory failed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum MemLockFailure {
    /// Without CAP_IPC_LOCK the process may lock only RLIMIT_MEMLOCK bytes; locking all future
    /// mappings under such a limit would make later allocations and shared-memory mappings
    /// fail, so fesd does not try.
    #[error(
        "RLIMIT_MEMLOCK is {limit_kib} KiB and CAP_IPC_LOCK is missing; needs LimitMEMLOCK=infinity in the service unit"
    )]
    LimitTooLow {
        /// The soft limit [KiB].
        limit_kib: u64,
    },
    /// `mlockall` itself failed.
    #[error("mlockall: {0}")]
    Errno(Errno),
}

/// Keep freed heap memory in the process and serve large blocks from the locked heap instead of
/// fresh mappings, so that nothing allocated at start-up is returned and re-faulted later.
/// Returns false where the C library has no `mallopt` (non-glibc builds).
pub fn tune_malloc() -> bool {
    #[cfg(target_env = "gnu")]
    {
        // SAFETY: mallopt only changes allocator parameters; both values are documented ones
        // (a negative trim threshold disables trimming; 0 mmapped blocks forces the heap).
        unsafe {
            libc::mallopt(libc::M_TRIM_THRESHOLD, -1) == 1
                && libc::mallopt(libc::M_MMAP_MAX, 0) == 1
        }
    }
    #[cfg(not(target_env = "gnu"))]
    {
        false
    }
}

/// True when the effective capability set of this process holds capability `cap`.
fn has_capability(cap: u32) -> bool {
    let Ok(status) = std::fs::read_to_string("/proc/self/status") else {
        return false;
    };
    status
        .lines()
        .find_map(|l| l.strip_prefix("CapEff:"))
        .and_then(|hex| u64::from_str_radix(hex.trim(), 16).ok())
        .is_some_and(|bits| bits & (1u64 << cap) != 0)
}

/// True when this process may use SCHED_FIFO at `priority` (CAP_SYS_NICE or a high enough
/// RLIMIT_RTPRIO). A cheap pre-check for `fesd check`; the real answer is the attempt.
#[must_use]
pub fn may_use_fifo(priority: u8) -> bool {
    has_capability(CAP_SYS_NICE)
        || getrlimit(Resource::RLIMIT_RTPRIO).is_ok_and(|(soft, _)| soft >= u64::from(priority))
}

/// `mlockall(MCL_CURRENT | MCL_FUTURE)`, but only where it cannot make later mappings fail.
pub fn lock_memory() -> Result<(), RtSetupError> {
    if !has_capability(CAP_IPC_LOCK) {
        let (soft, _) = getrlimit(Resource::RLIMIT_MEMLOCK).map_err(|e| RtSetupError::MemLock {
            reason: MemLockFailure::Errno(e),
        })?;
        if soft != RLIM_INFINITY {
            return Err(RtSetupError::MemLock {
                reason: MemLockFailure::LimitTooLow {
                    limit_kib: soft / 1024,
                },
            });
        }
    }
    mlockall(MlockAllFlags::MCL_CURRENT | MlockAllFlags::MCL_FUTURE).map_err(|e| {
        RtSetupError::MemLock {
            reason: MemLockFailure::Errno(e),
        }
    })
}

/// `/dev/cpu_dma_latency` held at 0 µs for as long as this value lives.
#[derive(Debug)]
pub struct DmaLatencyGuard {
    _file: File,
}

/// Open `/dev/cpu_dma_latency` and write 0 to it; the request lasts until the guard drops.
pub fn hold_dma_latency() -> Result<DmaLatencyGuard, RtSetupError> {
    let err = |e: std::io::Error| RtSetupError::DmaLatency {
        errno: Errno::from_raw(e.raw_os_error().unwrap_or(libc::EIO)),
    };
    let mut file = std::fs::OpenOptions::new()
        .write(true)
        .open(DMA_LATENCY_PATH)
        .map_err(err)?;
    // The PM QoS interface takes a binary s32 in µs.
    file.write_all(&0i32.to_ne_bytes()).map_err(err)?;
    Ok(DmaLatencyGuard { _file: file })
}

/// The cores this process may run on, in ascending order.
#[must_use]
pub fn allowed_cpus() -> Vec<usize> {
    match sched_getaffinity(Pid::from_raw(0)) {
        Ok(set) => (0..CpuSet::count())
            .filter(|&c| set.is_set(c).unwrap_or(false))
            .collect(),
        Err(_) => Vec::new(),
    }
}

/// The default `rt.cpu`: the highest core this process may use (0 when that is unknown).
#[must_use]
pub fn default_rt_cpu() -> usize {
    allowed_cpus().last().copied().unwrap_or(0)
}

/// Block the termination signals fesd handles in the calling thread, so that they are delivered to the
/// main thread only and never interrupt the loop's sleep or a telemetry thread.
pub fn block_termination_signals() {
    let mut set = SigSet::empty();
    // Every signal `session::signals` handles (so its handlers run on the main thread).
    for sig in [
        Signal::SIGINT,
        Signal::SIGTERM,
        Signal::SIGHUP,
        Signal::SIGUSR1,
        Signal::SIGUSR2,
        Signal::SIGALRM,
        Signal::SIGQUIT,
        Signal::SIGABRT,
    ] {
        set.add(sig);
    }
    // Blocking signals in the calling thread cannot fail with a valid set.
    let _ = set.thread_block();
}

/// Pin the calling thread to `cpu`. A core that does not exist, is offline or lies outside
/// the process's cpuset is [`AffinityFailure::NotAllowed`] (the kernel's EINVAL).
pub fn pin_current_thread(cpu: usize) -> Result<(), RtSetupError> {
    let not_allowed = || RtSetupError::Affinity {
        cpu,
        reason: AffinityFailure::NotAllowed {
            highest_allowed: default_rt_cpu(),
        },
    };
    let mut set = CpuSet::new();
    set.set(cpu).map_err(|_| not_allowed())?;
    sched_setaffinity(Pid::from_raw(0), &set).map_err(|e| {
        if e == Errno::EINVAL {
            not_allowed()
        } else {
            RtSetupError::Affinity {
                cpu,
                reason: AffinityFailure::Errno(e),
            }
        }
    })
}

/// Keep the calling (non-rt) thread off `rt_cpu` when there is another core to run on, so the
/// telemetry threads never compete with the loop for its core. Best-effort: failing to move a
/// helper thread changes nothing about correctness.
pub fn keep_off_cpu(rt_cpu: usize) {
    let others: Vec<usize> = allowed_cpus()
        .into_iter()
        .filter(|&c| c != rt_cpu)
        .collect();
    if others.is_empty() {
        return;
    }
    let mut set = CpuSet::new();
    for c in others {
        let _ = set.set(c);
    }
    let _ = sched_setaffinity(Pid::from_raw(0), &set);
}

/// Put the calling thread under SCHED_FIFO at `priority`.
pub fn set_fifo_priority(priority: u8) -> Result<(), RtSetupError> {
    let param = libc::sched_param {
        sched_priority: i32::from(priority),
    };
    // SAFETY: pthread_self() is the calling thread, and `param` is a valid sched_param.
    let rc = unsafe { libc::pthread_setschedparam(libc::pthread_self(), libc::SCHED_FIFO, &param) };
    if rc == 0 {
        Ok(())
    } else {
        Err(RtSetupError::Priority {
            priority,
            errno: Errno::from_raw(rc),
        })
    }
}

/// Bytes touched per recursion step of [`prefault_stack`].
const PREFAULT_CHUNK: usize = 16 * 1024;

/// Touch `kb` KiB of stack below the caller's frame, so the loop never page-faults on its stack.
#[inline(never)]
pub fn prefault_stack(kb: usize) {
    fn touch(remaining: usize) {
        let mut chunk = [0u8; PREFAULT_CHUNK];
        // black_box keeps the write (and so the page fault) from being optimised away.
        std::hint::black_box(&mut chunk);
        if remaining > PREFAULT_CHUNK {
            touch(remaining - PREFAULT_CHUNK);
        }
        std::hint::black_box(&chunk);
    }
    touch(kb * 1024);
}

/// The rt thread's own set-up, in order: block termination signals, pin, SCHED_FIFO, prefault
/// the stack. Returns every step that failed (the thread carries on either way; main decides).
pub fn setup_rt_thread(priority: u8, cpu: usize, stack_kb: usize) -> Vec<RtSetupError> {
    let mut errors = Vec::new();
    block_termination_signals();
    if let Err(e) = pin_current_thread(cpu) {
        errors.push(e);
    }
    if let Err(e) = set_fifo_priority(priority) {
        errors.push(e);
    }
    prefault_stack(stack_kb);
    errors
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_default_cpu_is_the_highest_allowed_core() {
        let cpus = allowed_cpus();
        assert!(!cpus.is_empty());
        assert_eq!(default_rt_cpu(), *cpus.last().unwrap_or(&0));
    }

    #[test]
    fn pinning_to_a_core_that_does_not_exist_names_the_highest_allowed() {
        let Err(e) = pin_current_thread(100_000) else {
            panic!("pinning to core 100000 succeeded");
        };
        assert!(matches!(
            e,
            RtSetupError::Affinity {
                cpu: 100_000,
                reason: AffinityFailure::NotAllowed { .. }
            }
        ));
        assert!(e.to_string().contains("highest allowed"));
    }

    #[test]
    fn prefaulting_the_stack_returns() {
        // Runs on a test thread with the default 2 MiB stack.
        prefault_stack(512);
    }

    #[test]
    fn dma_latency_is_optional_and_the_rest_is_required() {
        let dma = RtSetupError::DmaLatency {
            errno: Errno::EACCES,
        };
        let prio = RtSetupError::Priority {
            priority: 80,
            errno: Errno::EPERM,
        };
        assert!(!dma.is_required());
        assert!(prio.is_required());
        assert!(prio.to_string().contains("LimitRTPRIO"));
    }
}
