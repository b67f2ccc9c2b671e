//! Slow work the cycle thread hands off: a thread that takes items in order and does what
//! may block on the disk or a terminal. On the VM's shared checkout the SecOC floor's write
//! (a file, two fsyncs and a rename) took 7-8 ms and a line to stderr 2-4 ms: together most
//! of a 100 Hz cycle, right between arming and the road's first set, which then went out
//! late enough to trip the actuators' watchdog.

use std::sync::mpsc::{channel, Sender};
use std::thread::JoinHandle;

/// The helper's stack: it only formats and writes.
const STACK_BYTES: usize = 64 * 1024;

/// A thread doing `work` on each item handed to it, in order, until the first error.
#[derive(Debug)]
pub struct HelperThread<T, E> {
    items: Option<Sender<T>>,
    thread: Option<JoinHandle<Result<(), E>>>,
}

impl<T: Send + 'static, E: Send + 'static> HelperThread<T, E> {
    /// Starts the thread `name`; it inherits the calling thread's CPU and scheduling, so it
    /// must start before the cycle thread takes its CPU and priority.
    pub fn start(
        name: &str,
        mut work: impl FnMut(T) -> Result<(), E> + Send + 'static,
    ) -> std::io::Result<Self> {
        let (items, received) = channel::<T>();
        let thread = std::thread::Builder::new()
            .name(name.to_string())
            .stack_size(STACK_BYTES)
            .spawn(move || received.into_iter().try_for_each(&mut work))?;
        Ok(Self {
            items: Some(items),
            thread: Some(thread),
        })
    }

    /// Hands `item` over without waiting. After an error the thread has stopped and the
    /// item is dropped: [`HelperThread::finish`] reports the error.
    pub fn hand(&self, item: T) {
        if let Some(items) = &self.items {
            let _ = items.send(item);
        }
    }

    /// Waits for every item handed so far; the first error, if there was one.
    pub fn finish(mut self) -> Result<(), E> {
        self.join()
    }

    fn join(&mut self) -> Result<(), E> {
        drop(self.items.take());
        match self.thread.take().map(JoinHandle::join) {
            Some(Ok(result)) => result,
            // The work panicked: its panic message is on stderr already.
            Some(Err(_)) | None => Ok(()),
        }
    }
}

impl<T, E> Drop for HelperThread<T, E> {
    fn drop(&mut self) {
        drop(self.items.take());
        if let Some(thread) = self.thread.take() {
            let _ = thread.join();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::{Arc, Mutex};

    #[test]
    fn every_item_is_worked_in_order_and_the_first_error_is_reported() {
        let seen = Arc::new(Mutex::new(Vec::new()));
        let log = Arc::clone(&seen);
        let helper = HelperThread::start("test", move |i: u32| {
            log.lock().unwrap().push(i);
            if i == 3 {
                Err(format!("item {i}"))
            } else {
                Ok(())
            }
        })
        .unwrap();
        for i in 0..6 {
            helper.hand(i);
        }
        assert_eq!(helper.finish(), Err("item 3".to_string()));
        // The thread stopped at the error: the items after it were dropped.
        assert_eq!(*seen.lock().unwrap(), vec![0, 1, 2, 3]);
    }

    #[test]
    fn a_dropped_helper_still_works_what_it_was_handed() {
        let seen = Arc::new(Mutex::new(0u32));
        let count = Arc::clone(&seen);
        let helper: HelperThread<u32, ()> = HelperThread::start("test", move |_| {
            std::thread::sleep(std::time::Duration::from_millis(5));
            *count.lock().unwrap() += 1;
            Ok(())
        })
        .unwrap();
        for i in 0..10 {
            helper.hand(i);
        }
        drop(helper);
        assert_eq!(*seen.lock().unwrap(), 10);
    }
}
