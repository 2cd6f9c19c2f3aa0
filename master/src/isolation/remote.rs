//! The master's side: [`RemoteSlave`], a [`Slave`] whose FMU runs in a child process.

use std::collections::VecDeque;
use std::ffi::c_int;
use std::io::{self, Read, Write};
use std::ops::Range;
use std::os::fd::AsRawFd;
use std::os::unix::process::CommandExt;
use std::path::Path;
use std::process::{Child, ChildStdin, ChildStdout, Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

use thiserror::Error;

use super::protocol::{
    fill, invalid, push_frame, Out, Reply, Request, CAN_INTERPOLATE_INPUTS, CAN_SAVE_STATE, DONE,
    MAGIC, MAX_FRAME, OUTPUT_DERIVATIVE_ORDER_SHIFT, SKIPPED,
};
use super::sys::{describe_exit, readable};
use super::{shm, HOST_COMMAND, SHM_ENV};
use crate::importer::{InstanceOptions, Integration};
use crate::interrupt;
use crate::slave::{FmiVersion, Slave, SlaveError, StepOutcome};
use crate::system::Carrier;

#[derive(Debug, Error)]
pub enum IsolationError {
    #[error("instance `{instance}`: cannot start the slave process {host}: {source}")]
    Spawn {
        instance: String,
        host: String,
        #[source]
        source: io::Error,
    },
    #[error("instance `{instance}`: {message}")]
    Start { instance: String, message: String },
}

/// A reply the master still waits for, in the order the requests went.
#[derive(Clone, Copy, Debug)]
enum Expect {
    /// An answer of `Done`, or the failure of `call` (a set held back, or a call alone).
    Ack(&'static str),
    /// The answer to the step [`RemoteSlave::start_step`] sent.
    Step,
    /// An output read sent with a step, into `fetched[index]` of that `generation`.
    Fetch { generation: u64, index: usize },
    /// An answer its caller reads itself (or, abandoned after an earlier failure, drops).
    Call(&'static str),
}

/// The outputs read right after a step, before the algorithm asks for them: the reads
/// that followed the previous step, in the same order.
#[derive(Debug)]
struct Fetched {
    carrier: Carrier,
    vrs: Vec<u32>,
    /// The read's request number.
    seq: u64,
    reals: Vec<f64>,
    integers: Vec<i32>,
    booleans: Vec<bool>,
    /// Set when its answer arrived.
    result: Option<Result<(), SlaveError>>,
}

/// A step sent ahead of its [`Slave::do_step`].
#[derive(Debug)]
struct Started {
    time: f64,
    step: f64,
    seq: u64,
    result: Option<Result<StepOutcome, SlaveError>>,
}

impl Started {
    /// Whether it is the step from `time` of `step`, to the bit.
    fn is(&self, time: f64, step: f64) -> bool {
        self.time.to_bits() == time.to_bits() && self.step.to_bits() == step.to_bits()
    }
}

/// How long the master waits awake for an answer before it sleeps on the child's pipe:
/// longer than a quick FMU step and the child's turn to run, yielding its core past the
/// first microsecond so that the child it waits for runs if they share it.
const MASTER_SPIN: shm::Spin = shm::Spin {
    busy: Duration::from_micros(1),
    yielding: Duration::from_micros(100),
};

/// A slave in a child process.
///
/// Every answer is awaited at most the call timeout. When the child dies or does not
/// answer in time, the call fails saying so, the child is killed, and every later call fails
/// at once: the FMU's state is lost with its process. Dropping closes the child's stdin, on
/// which it frees its instance and exits (it is killed if it does not within the timeout).
///
/// Calls go out in batches (see the module's documentation): sets held back while
/// [`Slave::hold_sets`] is on, a step with the reads that followed the previous one. The
/// reads are served from the step's answer as long as the algorithm asks for the same
/// ones in the same order, before any other call on this slave; the FMU answered them
/// right after the step, where nothing but its own calls could change them.
pub struct RemoteSlave {
    name: String,
    child: Child,
    /// The requests go through `ring`'s sender, the answers come through its receiver; the
    /// pipes only wake a side that sleeps (a byte) and tell of the other's end: the child's
    /// stdin closes when the master is done, its stdout when it dies.
    ring: shm::Ends,
    stdin: Option<ChildStdin>,
    stdout: Option<ChildStdout>,
    /// The child's stdout reached its end: no more answers beyond those in the ring.
    ended: bool,
    /// What the child said it can do in its first answer.
    capabilities: u8,
    /// Bytes from the child: `input[start..end]` not yet consumed.
    input: Vec<u8>,
    start: usize,
    end: usize,
    /// Requests not yet sent, as frames, and how many.
    out: Vec<u8>,
    unsent: usize,
    /// The answers outstanding, oldest first; `settled` answers have been consumed and
    /// `queued` requests made, so the front of `expect` is request `settled`.
    expect: VecDeque<Expect>,
    settled: u64,
    queued: u64,
    hold: bool,
    /// The last set held back whose answer has not been checked.
    last_held: Option<u64>,
    /// The save sent ahead by [`Slave::start_save`], not yet claimed by its `save_state`.
    presaved: Option<u64>,
    started: Option<Started>,
    fetched: Vec<Fetched>,
    /// Bumped whenever the outstanding reads of `fetched` no longer belong to it.
    generation: u64,
    /// Since the last step, the reads of `fetched` have been asked for in order (`serving`)
    /// up to `position`; `observing` ends with the first call that is not a read.
    observing: bool,
    serving: bool,
    position: usize,
    timeout: Duration,
    /// Why the child can no longer be called, once that is so.
    gone: Option<String>,
    /// The FMU's version, whose names the errors give its calls ([`RemoteSlave::speaking`]).
    version: FmiVersion,
}

impl std::fmt::Debug for RemoteSlave {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RemoteSlave")
            .field("name", &self.name)
            .field("pid", &self.child.id())
            .field("gone", &self.gone)
            .finish_non_exhaustive()
    }
}

impl RemoteSlave {
    /// Starts `host` (the `cosim` binary) as `host slave-host FMU NAME` and waits, at most
    /// `timeout`, for it to report the instance made.
    pub fn spawn(
        host: &Path,
        fmu: &Path,
        name: &str,
        options: &InstanceOptions,
        timeout: Duration,
    ) -> Result<RemoteSlave, IsolationError> {
        RemoteSlave::spawn_with(host, fmu, name, options, None, timeout)
    }

    /// [`RemoteSlave::spawn`], the child running the FMU as Model Exchange, integrated as
    /// `model_exchange` says, when that is given.
    pub fn spawn_with(
        host: &Path,
        fmu: &Path,
        name: &str,
        options: &InstanceOptions,
        model_exchange: Option<Integration>,
        timeout: Duration,
    ) -> Result<RemoteSlave, IsolationError> {
        let shared = |source: io::Error| IsolationError::Spawn {
            instance: name.to_owned(),
            host: host.display().to_string(),
            source: io::Error::new(source.kind(), format!("shared memory: {source}")),
        };
        let (shared_fd, ring) = shm::create().map_err(shared)?;
        let passed = shared_fd.as_raw_fd();
        let mut command = Command::new(host);
        command.arg(HOST_COMMAND).arg(fmu).arg(name);
        command.env(SHM_ENV, passed.to_string());
        // SAFETY: the closure only calls fcntl, which is async-signal-safe, on a descriptor
        // open in the parent (so in the child between fork and exec).
        unsafe {
            command.pre_exec(move || shm::inherit(passed));
        }
        if options.logging_on {
            command.arg("--logging-on");
        }
        if options.verbose {
            command.arg("--verbose");
        }
        if let Some(integration) = model_exchange {
            command.arg("--model-exchange").arg(integration.to_arg());
        }
        command
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit())
            // Its own process group: Ctrl-C in a terminal interrupts the master, which
            // stops the run between steps and ends the children itself, rather than
            // killing the children under a master still waiting for their answers.
            .process_group(0);
        let spawned = command.spawn();
        // The child has its own descriptor now (and the mapping stays in this process).
        drop(shared_fd);
        let mut child = spawned.map_err(|source| IsolationError::Spawn {
            instance: name.to_owned(),
            host: host.display().to_string(),
            source,
        })?;
        let stdin = child.stdin.take();
        let stdout = child.stdout.take();
        let mut slave = RemoteSlave {
            name: name.to_owned(),
            child,
            ring,
            stdin,
            stdout,
            ended: false,
            capabilities: 0,
            input: vec![0; 1 << 16],
            start: 0,
            end: 0,
            out: Vec::with_capacity(1 << 12),
            unsent: 0,
            expect: VecDeque::new(),
            settled: 0,
            queued: 0,
            hold: false,
            last_held: None,
            presaved: None,
            started: None,
            fetched: Vec::new(),
            generation: 0,
            observing: false,
            serving: false,
            position: 0,
            timeout,
            gone: None,
            version: FmiVersion::Fmi2,
        };
        let start = |message: String| IsolationError::Start {
            instance: name.to_owned(),
            message,
        };
        match slave.receive("fmi2Instantiate") {
            Ok(range) => match slave.input[range]
                .strip_prefix(MAGIC)
                .and_then(|rest| rest.split_first())
                .map(|(&capabilities, reply)| (capabilities, Reply::decode(reply)))
            {
                Some((capabilities, Ok(Reply::Done))) => {
                    slave.capabilities = capabilities;
                    Ok(slave)
                }
                Some((_, Ok(Reply::Failed { message, .. }))) => Err(start(message)),
                _ => {
                    let why = slave.abandon("the slave process does not speak the protocol");
                    Err(start(why))
                }
            },
            Err(e) => Err(start(e.message)),
        }
    }

    /// The child's process id.
    pub fn pid(&self) -> u32 {
        self.child.id()
    }

    /// The slave, its errors naming the calls as FMI `version` does (the protocol names
    /// them as the `Slave` trait does).
    pub fn speaking(mut self, version: FmiVersion) -> RemoteSlave {
        self.version = version;
        self
    }

    fn error(&self, call: &'static str, status: &str, message: String) -> SlaveError {
        SlaveError {
            slave: self.name.clone(),
            call: self.version.call(call),
            status: status.to_owned(),
            message,
        }
    }

    /// Waits at most `timeout` for the child to exit.
    fn wait_exit(&mut self, timeout: Duration) -> Option<ExitStatus> {
        let deadline = Instant::now() + timeout;
        loop {
            match self.child.try_wait() {
                Ok(Some(status)) => return Some(status),
                Ok(None) if Instant::now() < deadline => {
                    std::thread::sleep(Duration::from_millis(2))
                }
                _ => return None,
            }
        }
    }

    /// Kills the child and records `why` for every later call; returns the full reason.
    fn abandon(&mut self, why: &str) -> String {
        let _ = self.child.kill();
        let _ = self.child.wait();
        let why = format!("{why}; the slave process (pid {}) was killed", self.pid());
        self.gone = Some(why.clone());
        why
    }

    /// The child closed its output: it died, or is about to. Says how.
    fn lost(&mut self, call: &'static str) -> SlaveError {
        let why = match self.wait_exit(self.timeout) {
            Some(status) => {
                let why = format!(
                    "the slave process (pid {}) {}",
                    self.pid(),
                    describe_exit(status)
                );
                self.gone = Some(why.clone());
                why
            }
            None => self.abandon("the slave process closed its output but did not exit"),
        };
        self.error(call, "nothing", why)
    }

    fn not_understood(&mut self, call: &'static str, e: &io::Error) -> SlaveError {
        let why = self.abandon(&format!("its answer is not understood ({e})"));
        self.error(call, "nothing", why)
    }

    /// A whole frame at the front of the input: its payload's range in `input`.
    fn complete_frame(&mut self) -> io::Result<Option<Range<usize>>> {
        let available = &self.input[self.start..self.end];
        let Some(length) = available.get(..4) else {
            return Ok(None);
        };
        let mut b = [0; 4];
        b.copy_from_slice(length);
        let n = u32::from_le_bytes(b) as usize;
        if n > MAX_FRAME {
            return Err(invalid(format!("a frame of {n} bytes")));
        }
        if available.len() < 4 + n {
            // Room for the whole frame, once what was consumed is dropped.
            if 4 + n > self.input.len() {
                self.input.resize(4 + n, 0);
            }
            return Ok(None);
        }
        let begin = self.start + 4;
        self.start = begin + n;
        Ok(Some(begin..begin + n))
    }

    /// Takes what the child wrote into the ring since the last look, making room in
    /// `input` (by dropping what was consumed, or growing it) when it is full.
    fn read_more(&mut self) -> io::Result<usize> {
        if self.start == self.end {
            self.start = 0;
            self.end = 0;
        } else if self.end == self.input.len() {
            if self.start > 0 {
                self.input.copy_within(self.start..self.end, 0);
                self.end -= self.start;
                self.start = 0;
            } else {
                let grown = 2 * self.input.len();
                self.input.resize(grown, 0);
            }
        }
        let n = self.ring.rx.read(&mut self.input[self.end..])?;
        self.end += n;
        Ok(n)
    }

    /// Waits at most `timeout` for the child's pipe: a byte (a wake-up, discarded) or its
    /// end, which is noted in `ended`. Says whether the wait was cut short by a signal or
    /// its time ran out without either (`Ok(false)`).
    fn wait_pipe(&mut self, fd: c_int, timeout: Duration) -> io::Result<bool> {
        if !readable(fd, timeout)? {
            return Ok(false);
        }
        let mut bytes = [0u8; 64];
        match self.stdout.as_mut().map(|stdout| stdout.read(&mut bytes)) {
            Some(Ok(0)) | Some(Err(_)) | None => self.ended = true,
            Some(Ok(_)) => {}
        }
        Ok(true)
    }

    /// The next answer's payload (its range in `input`), awaited at most the timeout, or
    /// the error that ends this slave, named as `call`.
    ///
    /// Spins briefly for it, then sleeps on the child's pipe, in slices, so that a SIGINT
    /// while an FMU takes long (or hangs) ends the wait rather than leaving the user to
    /// wait out the timeout. The child wakes the master once it answered every request it
    /// has; answers it wrote before it crashed or hung are in the ring, and taken before
    /// the crash or the hang is reported, so the call blamed is the one that did not answer.
    fn receive(&mut self, call: &'static str) -> Result<Range<usize>, SlaveError> {
        const SLICE: Duration = Duration::from_millis(100);
        let fd = match self.stdout.as_ref() {
            Some(stdout) => stdout.as_raw_fd(),
            None => return Err(self.lost(call)),
        };
        let mut deadline = None;
        loop {
            match self.complete_frame() {
                Ok(Some(range)) => return Ok(range),
                Ok(None) => {}
                Err(e) => return Err(self.not_understood(call, &e)),
            }
            match self.read_more() {
                Ok(0) => {}
                Ok(_) => continue,
                Err(e) => return Err(self.not_understood(call, &e)),
            }
            if self.ended {
                return Err(self.lost(call));
            }
            if self.ring.rx.spin(MASTER_SPIN) {
                continue;
            }
            let now = Instant::now();
            let deadline = *deadline.get_or_insert(now + self.timeout);
            let left = deadline.saturating_duration_since(now);
            if left.is_zero() {
                let why = self.abandon(&format!(
                    "no answer within {} s (the FMU hangs, or needs a longer --call-timeout)",
                    self.timeout.as_secs_f64()
                ));
                return Err(self.error(call, "nothing", why));
            }
            if !self.ring.rx.announce_sleep() {
                continue;
            }
            let slice = left.min(SLICE);
            let waiting = Instant::now();
            let woken = self.wait_pipe(fd, slice);
            self.ring.rx.awake();
            match woken {
                Ok(true) => {}
                Ok(false) => {
                    // The signal itself cuts a wait short (EINTR): the answer is given up
                    // only when a whole slice passed without it, so that a SIGINT during a
                    // quick call stops the run at the next row, as in-process, and only an
                    // FMU that takes long is abandoned.
                    let whole_slice = waiting.elapsed() >= slice;
                    if let Some(signum) = interrupt::received().filter(|_| whole_slice) {
                        // What the child answered in the meantime counts.
                        if self.ring.rx.pending() {
                            continue;
                        }
                        let why = self.abandon(&format!(
                            "interrupted by {} while waiting for the answer",
                            interrupt::signal_name(signum)
                        ));
                        return Err(self.error(call, "nothing", why));
                    }
                }
                Err(_) => return Err(self.lost(call)),
            }
        }
    }

    /// Fails at once when the child is gone.
    fn usable(&self, call: &'static str) -> Result<(), SlaveError> {
        match &self.gone {
            Some(why) => Err(self.error(call, "not called", why.clone())),
            None => Ok(()),
        }
    }

    /// Adds a request to the next batch; returns its number.
    fn queue(&mut self, request: Request<'_>, expect: Expect) -> io::Result<u64> {
        let continues = self.unsent > 0;
        push_frame(&mut self.out, |out| request.encode_into(out, continues))?;
        self.unsent += 1;
        self.expect.push_back(expect);
        self.queued += 1;
        Ok(self.queued - 1)
    }

    /// [`RemoteSlave::queue`] for a call that fails at once when its request is refused.
    fn queue_call(
        &mut self,
        call: &'static str,
        request: Request<'_>,
        expect: Expect,
    ) -> Result<u64, SlaveError> {
        self.queue(request, expect)
            .map_err(|e| self.error(call, "not called", e.to_string()))
    }

    /// Sends the batch: writes it into the ring and wakes the child if it sleeps. A batch
    /// larger than the ring goes in turns, the answers taken meanwhile so that the child
    /// never waits for room on its side while the master waits on this one. A child that
    /// cannot take it is gone: the answers awaited say how.
    fn send(&mut self) {
        if self.unsent == 0 {
            return;
        }
        self.unsent = 0;
        let mut at = 0;
        let mut deadline = None;
        while at < self.out.len() {
            let written = self.ring.tx.write(&self.out[at..]);
            self.wake_child();
            match written {
                Ok(n) => at += n,
                Err(e) => {
                    self.abandon(&format!(
                        "its side of the shared memory is not understood ({e})"
                    ));
                    break;
                }
            }
            if at == self.out.len() {
                break;
            }
            // The ring is full: the child takes it in as it answers.
            let now = Instant::now();
            let deadline = *deadline.get_or_insert(now + self.timeout);
            let Some(fd) = self.stdout.as_ref().map(AsRawFd::as_raw_fd) else {
                break;
            };
            if now >= deadline || self.ended || self.read_more().is_err() {
                // The wait for the answers reports it.
                break;
            }
            let _ = self.wait_pipe(fd, Duration::from_millis(1));
        }
        self.out.clear();
    }

    /// Writes a byte down the child's stdin if it sleeps waiting for requests.
    fn wake_child(&mut self) {
        if !self.ring.peer.take_sleep() {
            return;
        }
        if let Some(stdin) = self.stdin.as_mut() {
            if stdin.write_all(&[0]).is_err() {
                drop(self.stdin.take());
            }
        }
    }

    /// The answers up to request `n`, taken in order: fetched reads stored, the step's
    /// outcome kept for [`Slave::do_step`]; the first failed call's error returned.
    fn settle(&mut self, n: u64) -> Result<(), SlaveError> {
        while self.settled <= n {
            let Some(&expect) = self.expect.front() else {
                break;
            };
            let call = match expect {
                Expect::Ack(call) | Expect::Call(call) => call,
                Expect::Step => "fmi2DoStep",
                Expect::Fetch { index, .. } => self
                    .fetched
                    .get(index)
                    .map_or("fmi2GetReal", |f| Request::get(f.carrier, &[]).call()),
            };
            self.usable(call)?;
            let range = self.receive(call)?;
            self.expect.pop_front();
            self.settled += 1;
            let payload = &self.input[range];
            let tag = payload.first().copied();
            let failed = |payload: &[u8]| match Reply::decode(payload) {
                Ok(Reply::Failed {
                    call: named,
                    status,
                    message,
                }) => Ok((named, status, message)),
                Ok(other) => Err(invalid(format!("it answered {other:?}"))),
                Err(e) => Err(e),
            };
            match expect {
                Expect::Ack(_) => match tag {
                    Some(DONE | SKIPPED) if payload.len() == 1 => {}
                    _ => {
                        return match failed(payload) {
                            Ok((named, status, message)) => {
                                Err(self.error(interned(&named, call), &status, message))
                            }
                            Err(e) => Err(self.not_understood(call, &e)),
                        }
                    }
                },
                Expect::Call(_) => {}
                Expect::Step => {
                    let outcome = match Reply::decode(payload) {
                        Ok(Reply::Done) => Ok(StepOutcome::Complete),
                        Ok(Reply::Terminated { time }) => Ok(StepOutcome::Terminated { time }),
                        Ok(Reply::Failed {
                            call: named,
                            status,
                            message,
                        }) => Err(self.error(interned(&named, call), &status, message)),
                        Ok(Reply::Skipped) => {
                            Err(self.error(call, "not called", "an earlier call failed".into()))
                        }
                        Ok(other) => {
                            let why = self.abandon(&format!("it answered {other:?}"));
                            Err(self.error(call, "a wrong answer", why))
                        }
                        Err(e) => Err(self.not_understood(call, &e)),
                    };
                    if let Some(started) = self.started.as_mut() {
                        started.result = Some(outcome);
                    }
                }
                Expect::Fetch { generation, index } => {
                    if generation != self.generation || index >= self.fetched.len() {
                        continue;
                    }
                    let f = &mut self.fetched[index];
                    let out = match f.carrier {
                        Carrier::Real => Out::Real(&mut f.reals),
                        Carrier::Integer => Out::Integer(&mut f.integers),
                        Carrier::Boolean => Out::Boolean(&mut f.booleans),
                        // Never learnt: 64-bit and text reads are made where they stand
                        // (see `get`), so no fetch of them is ever queued.
                        Carrier::Integer64 | Carrier::Text => continue,
                    };
                    let result = match (tag, fill(payload, out)) {
                        (_, Ok(())) => Ok(()),
                        (Some(SKIPPED), _) => {
                            Err(self.error(call, "not called", "an earlier call failed".into()))
                        }
                        (_, Err(e)) => match failed(payload) {
                            Ok((named, status, message)) => {
                                Err(self.error(interned(&named, call), &status, message))
                            }
                            Err(_) => Err(self.not_understood(call, &e)),
                        },
                    };
                    self.fetched[index].result = Some(result);
                }
            }
        }
        Ok(())
    }

    /// Sends `request` with whatever is held back and returns once it is answered.
    fn call_done(&mut self, request: Request<'_>) -> Result<(), SlaveError> {
        let call = request.call();
        self.usable(call)?;
        self.stop_observing();
        let n = self.queue_call(call, request, Expect::Ack(call))?;
        self.send();
        self.settle(n)
    }

    /// A set: held back, or sent and answered.
    fn set(&mut self, request: Request<'_>) -> Result<(), SlaveError> {
        let call = request.call();
        self.usable(call)?;
        self.stop_observing();
        let n = self.queue_call(call, request, Expect::Ack(call))?;
        if self.hold {
            self.last_held = Some(n);
            return Ok(());
        }
        self.send();
        self.settle(n)
    }

    /// A call other than a read ends the reads served from the step's answer: what was
    /// read so far is what the next step fetches.
    fn stop_observing(&mut self) {
        if self.observing {
            self.observing = false;
            if self.serving {
                self.fetched.truncate(self.position);
                self.generation += 1;
            }
        }
    }

    fn get(
        &mut self,
        call: &'static str,
        carrier: Carrier,
        vrs: &[u32],
        out: Out<'_>,
    ) -> Result<(), SlaveError> {
        self.usable(call)?;
        check_lengths(self, call, vrs.len(), out.len())?;
        // The reads learnt and sent ahead with the step hold numbers of 32 bits at most:
        // a wide or text read is made where it stands, and ends the reads served ahead.
        if matches!(carrier, Carrier::Integer64 | Carrier::Text) {
            self.stop_observing();
        } else if self.observing {
            let index = self.position;
            let fetched = self
                .fetched
                .get(index)
                .filter(|f| self.serving && f.carrier == carrier && f.vrs == vrs)
                .map(|f| f.seq);
            if let Some(n) = fetched {
                self.position += 1;
                self.settle(n)?;
                let f = &mut self.fetched[index];
                return match (f.result.take(), out) {
                    (Some(Ok(())), Out::Real(out)) => {
                        out.copy_from_slice(&f.reals);
                        Ok(())
                    }
                    (Some(Ok(())), Out::Integer(out)) => {
                        out.copy_from_slice(&f.integers);
                        Ok(())
                    }
                    (Some(Ok(())), Out::Boolean(out)) => {
                        out.copy_from_slice(&f.booleans);
                        Ok(())
                    }
                    (Some(Err(e)), _) => Err(e),
                    // Never fetched ahead (see above).
                    (Some(Ok(())), Out::Integer64(_) | Out::Text(_)) | (None, _) => {
                        Err(self.error(call, "nothing", "no answer was read".into()))
                    }
                };
            }
            if self.serving {
                self.serving = false;
                self.fetched.truncate(index);
                self.generation += 1;
            }
            // Learnt for the next step.
            self.fetched.push(Fetched {
                carrier,
                vrs: vrs.to_vec(),
                seq: 0,
                reals: vec![
                    0.0;
                    if carrier == Carrier::Real {
                        vrs.len()
                    } else {
                        0
                    }
                ],
                integers: vec![
                    0;
                    if carrier == Carrier::Integer {
                        vrs.len()
                    } else {
                        0
                    }
                ],
                booleans: vec![
                    false;
                    if carrier == Carrier::Boolean {
                        vrs.len()
                    } else {
                        0
                    }
                ],
                result: None,
            });
            self.position += 1;
        }
        let n = self.queue_call(call, Request::get(carrier, vrs), Expect::Call(call))?;
        self.answer(call, n, out)
    }

    /// Sends the call queued as `n` with what is held back, and reads its values into
    /// `out` (the calls before it settled first, so their failures surface first).
    fn answer(&mut self, call: &'static str, n: u64, out: Out<'_>) -> Result<(), SlaveError> {
        self.send();
        if n > 0 {
            self.settle(n - 1)?;
        }
        self.usable(call)?;
        let range = self.receive(call)?;
        self.expect.pop_front();
        self.settled += 1;
        let payload = &self.input[range];
        match fill(payload, out) {
            Ok(()) => Ok(()),
            Err(e) => match Reply::decode(payload) {
                Ok(Reply::Failed {
                    call: named,
                    status,
                    message,
                }) => Err(self.error(interned(&named, call), &status, message)),
                Ok(other) => {
                    let why = self.abandon(&format!("it answered {other:?}"));
                    Err(self.error(call, "a wrong answer", why))
                }
                Err(_) => Err(self.not_understood(call, &e)),
            },
        }
    }
}

/// The name the child gave the call that failed, as the `&'static str` a [`SlaveError`]
/// holds, or `requested` when it gave none. Each distinct name is kept once for the life of
/// the process: they are the importers' call names, a few dozen; past a bound (a child that
/// invents names) the request's own name is used.
fn interned(name: &str, requested: &'static str) -> &'static str {
    static NAMES: std::sync::Mutex<Vec<&'static str>> = std::sync::Mutex::new(Vec::new());
    if name.is_empty() || name == requested {
        return requested;
    }
    let mut names = NAMES
        .lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner);
    if let Some(known) = names.iter().find(|n| **n == name) {
        return known;
    }
    if names.len() >= 256 {
        return requested;
    }
    let kept: &'static str = Box::leak(name.to_owned().into_boxed_str());
    names.push(kept);
    kept
}

fn check_lengths(
    slave: &RemoteSlave,
    call: &'static str,
    vrs: usize,
    values: usize,
) -> Result<(), SlaveError> {
    if vrs == values {
        Ok(())
    } else {
        Err(slave.error(
            call,
            "a length mismatch",
            format!("{vrs} value references but {values} values"),
        ))
    }
}

impl Slave for RemoteSlave {
    fn name(&self) -> &str {
        &self.name
    }

    fn fmi_version(&self) -> FmiVersion {
        self.version
    }

    fn setup_experiment(
        &mut self,
        tolerance: Option<f64>,
        start: f64,
        stop: Option<f64>,
    ) -> Result<(), SlaveError> {
        self.call_done(Request::SetupExperiment {
            tolerance,
            start,
            stop,
        })
    }

    fn enter_initialization_mode(&mut self) -> Result<(), SlaveError> {
        self.call_done(Request::EnterInitializationMode)
    }

    fn exit_initialization_mode(&mut self) -> Result<(), SlaveError> {
        self.call_done(Request::ExitInitializationMode)
    }

    fn set_real(&mut self, vrs: &[u32], values: &[f64]) -> Result<(), SlaveError> {
        const CALL: &str = "fmi2SetReal";
        check_lengths(self, CALL, vrs.len(), values.len())?;
        self.set(Request::SetReal {
            vrs: vrs.into(),
            values: values.into(),
        })
    }

    fn get_real(&mut self, vrs: &[u32], values: &mut [f64]) -> Result<(), SlaveError> {
        self.get("fmi2GetReal", Carrier::Real, vrs, Out::Real(values))
    }

    fn set_integer(&mut self, vrs: &[u32], values: &[i32]) -> Result<(), SlaveError> {
        const CALL: &str = "fmi2SetInteger";
        check_lengths(self, CALL, vrs.len(), values.len())?;
        self.set(Request::SetInteger {
            vrs: vrs.into(),
            values: values.into(),
        })
    }

    fn get_integer(&mut self, vrs: &[u32], values: &mut [i32]) -> Result<(), SlaveError> {
        self.get(
            "fmi2GetInteger",
            Carrier::Integer,
            vrs,
            Out::Integer(values),
        )
    }

    fn set_boolean(&mut self, vrs: &[u32], values: &[bool]) -> Result<(), SlaveError> {
        const CALL: &str = "fmi2SetBoolean";
        check_lengths(self, CALL, vrs.len(), values.len())?;
        self.set(Request::SetBoolean {
            vrs: vrs.into(),
            values: values.into(),
        })
    }

    fn get_boolean(&mut self, vrs: &[u32], values: &mut [bool]) -> Result<(), SlaveError> {
        self.get(
            "fmi2GetBoolean",
            Carrier::Boolean,
            vrs,
            Out::Boolean(values),
        )
    }

    fn set_integer64(&mut self, vrs: &[u32], values: &[i128]) -> Result<(), SlaveError> {
        check_lengths(self, "fmi3SetInt64", vrs.len(), values.len())?;
        self.set(Request::SetInteger64 {
            vrs: vrs.into(),
            values: values.into(),
        })
    }

    fn get_integer64(&mut self, vrs: &[u32], values: &mut [i128]) -> Result<(), SlaveError> {
        self.get(
            "fmi3GetInt64",
            Carrier::Integer64,
            vrs,
            Out::Integer64(values),
        )
    }

    fn set_text(&mut self, vrs: &[u32], values: &[String]) -> Result<(), SlaveError> {
        check_lengths(self, "fmi2SetString", vrs.len(), values.len())?;
        self.set(Request::SetText {
            vrs: vrs.into(),
            values: values.into(),
        })
    }

    fn get_text(&mut self, vrs: &[u32], values: &mut [String]) -> Result<(), SlaveError> {
        self.get("fmi2GetString", Carrier::Text, vrs, Out::Text(values))
    }

    fn can_interpolate_inputs(&self) -> bool {
        self.capabilities & CAN_INTERPOLATE_INPUTS != 0
    }

    /// Held back with the sets, and sent with the step they are for.
    fn set_real_input_derivatives(
        &mut self,
        vrs: &[u32],
        orders: &[i32],
        values: &[f64],
    ) -> Result<(), SlaveError> {
        const CALL: &str = "fmi2SetRealInputDerivatives";
        check_lengths(self, CALL, vrs.len(), orders.len())?;
        check_lengths(self, CALL, vrs.len(), values.len())?;
        self.set(Request::SetRealInputDerivatives {
            vrs: vrs.into(),
            orders: orders.into(),
            values: values.into(),
        })
    }

    fn can_save_state(&self) -> bool {
        self.capabilities & CAN_SAVE_STATE != 0
    }

    /// Held back with the sets, and sent with the next call: the adaptive stepping saves
    /// every slave's state right before it starts their steps, so the save and the step
    /// go out together. A failed save is told by the next flush, named as itself; the
    /// step after it in the batch is then not made.
    fn save_state(&mut self) -> Result<(), SlaveError> {
        match self.presaved.take() {
            // Made already, before the step sent with it: the reads that step fetches
            // still stand (a save changes no output).
            Some(n) => {
                self.usable("fmi2GetFMUstate")?;
                if self.hold {
                    self.last_held = Some(n);
                    Ok(())
                } else {
                    self.send();
                    self.settle(n)
                }
            }
            None => self.set(Request::SaveState),
        }
    }

    fn start_save(&mut self) {
        if self.gone.is_some() {
            return;
        }
        self.stop_observing();
        // The request is a tag alone: it always fits a frame.
        self.presaved = self
            .queue(Request::SaveState, Expect::Ack("fmi2GetFMUstate"))
            .ok();
    }

    fn max_output_derivative_order(&self) -> u32 {
        u32::from((self.capabilities >> OUTPUT_DERIVATIVE_ORDER_SHIFT) & 3)
    }

    /// Sent at once with the sets held back, and answered, as a get is.
    fn get_real_output_derivatives(
        &mut self,
        vrs: &[u32],
        orders: &[i32],
        values: &mut [f64],
    ) -> Result<(), SlaveError> {
        const CALL: &str = "fmi2GetRealOutputDerivatives";
        self.usable(CALL)?;
        check_lengths(self, CALL, vrs.len(), orders.len())?;
        check_lengths(self, CALL, vrs.len(), values.len())?;
        self.stop_observing();
        let n = self.queue_call(
            CALL,
            Request::GetRealOutputDerivatives {
                vrs: vrs.into(),
                orders: orders.into(),
            },
            Expect::Call(CALL),
        )?;
        self.answer(CALL, n, Out::Real(values))
    }

    /// Held back as [`Slave::save_state`] is: a restore is followed by the step from the
    /// state restored.
    fn restore_state(&mut self) -> Result<(), SlaveError> {
        self.set(Request::RestoreState)
    }

    fn hold_sets(&mut self, hold: bool) -> bool {
        self.hold = hold;
        hold
    }

    fn flush(&mut self) -> Result<(), SlaveError> {
        match self.last_held.take() {
            Some(n) => {
                self.send();
                self.settle(n)
            }
            None => Ok(()),
        }
    }

    fn holding(&self) -> bool {
        self.last_held.is_some()
    }

    fn start_step(&mut self, time: f64, step: f64) {
        if self.gone.is_some() || self.started.as_ref().is_some_and(|s| s.is(time, step)) {
            return;
        }
        self.stop_observing();
        let Ok(n) = self.queue(Request::DoStep { time, step }, Expect::Step) else {
            return;
        };
        self.started = Some(Started {
            time,
            step,
            seq: n,
            result: None,
        });
        self.generation += 1;
        let generation = self.generation;
        let mut fetched = std::mem::take(&mut self.fetched);
        for (index, f) in fetched.iter_mut().enumerate() {
            f.result = None;
            // A read the size of one already made always fits a frame.
            f.seq = self
                .queue(
                    Request::get(f.carrier, &f.vrs),
                    Expect::Fetch { generation, index },
                )
                .unwrap_or(u64::MAX);
        }
        self.fetched = fetched;
        self.observing = true;
        self.serving = true;
        self.position = 0;
        self.send();
    }

    fn do_step(&mut self, time: f64, step: f64) -> Result<StepOutcome, SlaveError> {
        const CALL: &str = "fmi2DoStep";
        self.usable(CALL)?;
        if !self.started.as_ref().is_some_and(|s| s.is(time, step)) {
            self.start_step(time, step);
        }
        let Some(n) = self.started.as_ref().map(|s| s.seq) else {
            return Err(self.error(CALL, "not called", "the request was refused".into()));
        };
        let settled = self.settle(n);
        let started = self.started.take();
        settled?;
        match started.and_then(|s| s.result) {
            Some(outcome) => outcome,
            None => Err(self.error(CALL, "nothing", "no answer was read".into())),
        }
    }

    fn terminate(&mut self) -> Result<(), SlaveError> {
        self.call_done(Request::Terminate)
    }

    fn reset(&mut self) -> Result<(), SlaveError> {
        self.call_done(Request::Reset)
    }
}

impl Drop for RemoteSlave {
    fn drop(&mut self) {
        // End of input: the host frees its instance and exits.
        drop(self.stdin.take());
        if self.gone.is_none() && self.wait_exit(self.timeout).is_some() {
            return;
        }
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}
