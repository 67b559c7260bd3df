//! SIGINT, SIGTERM and SIGHUP end the process after removing the temporary files of writes in
//! progress (`container::remove_temporaries`), with exit status 128 + the signal's number;
//! SIGPIPE (a closed stdout) ends it quietly.
//!
//! The signals are blocked in every thread (the mask is inherited, so this runs first in
//! `main`, before any thread exists) and taken by one thread with `sigwait`: the cleanup runs
//! as ordinary code, not inside an asynchronous signal handler.

#[cfg(unix)]
pub fn install() {
    // SAFETY: plain libc calls on a zeroed, then initialised, signal set owned by this frame;
    // the set is copied into the waiting thread.
    unsafe {
        // A closed stdout (`skysvd eval … | head`) ends the process quietly, as for any Unix
        // tool, instead of a "failed printing to stdout" panic (Rust ignores SIGPIPE).
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
        let mut set: libc::sigset_t = std::mem::zeroed();
        libc::sigemptyset(&mut set);
        for sig in [libc::SIGINT, libc::SIGTERM, libc::SIGHUP] {
            libc::sigaddset(&mut set, sig);
        }
        if libc::pthread_sigmask(libc::SIG_BLOCK, &set, std::ptr::null_mut()) != 0 {
            return;
        }
        let spawned = std::thread::Builder::new()
            .name("signals".into())
            .stack_size(64 * 1024)
            .spawn(move || {
                let mut sig: libc::c_int = 0;
                while libc::sigwait(&set, &mut sig) != 0 {}
                skysvd::container::remove_temporaries();
                std::process::exit(128 + sig);
            });
        if spawned.is_err() {
            // No thread to take them: restore the default actions.
            libc::pthread_sigmask(libc::SIG_UNBLOCK, &set, std::ptr::null_mut());
        }
    }
}

#[cfg(not(unix))]
pub fn install() {}
