//! Each FMU in a child process of its own, so that one that crashes or hangs takes down or
//! blocks only its process: the master sees the crash (the child's exit status) or the hang
//! (no answer within a per-call timeout), kills the child, and reports which slave, which
//! call and, through the algorithm, at what time.
//!
//! The child is the `cosim` binary itself, run as `cosim slave-host FMU_DIR NAME`
//! ([`host`]): it loads the FMU, instantiates it and answers requests on its stdin with
//! replies on its stdout. Its stderr is the master's, so the FMU's log goes where it goes
//! in-process. The protocol is small and private to one build of `cosim` (the binary talks
//! to itself): frames of a little-endian `u32` length and a payload, the payload a tag byte
//! and the call's arguments. A request is one [`Slave`] method; every `f64` crosses as its
//! bit pattern, so an isolated run is bit for bit the in-process run.
//!
//! [`RemoteSlave`] is the master's side and implements [`Slave`]; the coupling algorithm
//! does not know the difference.

use std::ffi::c_int;
use std::fs::File;
use std::io::{self, BufReader, BufWriter, Read, Write};
use std::os::fd::FromRawFd;
use std::os::unix::process::{CommandExt, ExitStatusExt};
use std::path::Path;
use std::process::{Child, ChildStdin, Command, ExitStatus, Stdio};
use std::sync::mpsc::{self, Receiver, RecvTimeoutError};
use std::time::{Duration, Instant};

use thiserror::Error;

use crate::importer::{Fmu, InstanceOptions, LoadOptions};
use crate::interrupt;
use crate::slave::{Slave, SlaveError, StepOutcome};

/// The hidden `cosim` subcommand that runs [`host`].
pub const HOST_COMMAND: &str = "slave-host";

/// How long the master waits for one answer before it declares the FMU hung.
pub const DEFAULT_CALL_TIMEOUT: Duration = Duration::from_secs(10);

/// The first bytes the child sends: it is a `cosim` slave host speaking this protocol
/// (and not, say, an FMU that printed to stdout before the host could protect it).
const MAGIC: &[u8; 8] = b"cosim\0\x01\0";

/// Larger frames are garbage, not a request: refuse them rather than allocate.
const MAX_FRAME: usize = 1 << 26;

// Request tags.
const SETUP_EXPERIMENT: u8 = 1;
const ENTER_INITIALIZATION_MODE: u8 = 2;
const EXIT_INITIALIZATION_MODE: u8 = 3;
const SET_REAL: u8 = 4;
const GET_REAL: u8 = 5;
const SET_INTEGER: u8 = 6;
const GET_INTEGER: u8 = 7;
const SET_BOOLEAN: u8 = 8;
const GET_BOOLEAN: u8 = 9;
const DO_STEP: u8 = 10;
const TERMINATE: u8 = 11;

// Reply tags.
const DONE: u8 = 0;
const FAILED: u8 = 1;
const REALS: u8 = 2;
const INTEGERS: u8 = 3;
const BOOLEANS: u8 = 4;
const TERMINATED: u8 = 5;

/// One [`Slave`] call, as the child receives it.
#[derive(Clone, Debug, PartialEq)]
pub enum Request {
    SetupExperiment {
        tolerance: Option<f64>,
        start: f64,
        stop: Option<f64>,
    },
    EnterInitializationMode,
    ExitInitializationMode,
    SetReal {
        vrs: Vec<u32>,
        values: Vec<f64>,
    },
    GetReal {
        vrs: Vec<u32>,
    },
    SetInteger {
        vrs: Vec<u32>,
        values: Vec<i32>,
    },
    GetInteger {
        vrs: Vec<u32>,
    },
    SetBoolean {
        vrs: Vec<u32>,
        values: Vec<bool>,
    },
    GetBoolean {
        vrs: Vec<u32>,
    },
    DoStep {
        time: f64,
        step: f64,
    },
    Terminate,
}

/// The child's answer to one [`Request`].
#[derive(Clone, Debug, PartialEq)]
pub enum Reply {
    Done,
    Reals(Vec<f64>),
    Integers(Vec<i32>),
    Booleans(Vec<bool>),
    /// `fmi2DoStep` ended the simulation normally ([`StepOutcome::Terminated`]).
    Terminated {
        time: Option<f64>,
    },
    /// The call failed in the child: the [`SlaveError`]'s status and message.
    Failed {
        status: String,
        message: String,
    },
}

/// Builds one payload.
struct Encoder(Vec<u8>);

impl Encoder {
    fn new(tag: u8) -> Encoder {
        Encoder(vec![tag])
    }
    fn u32(mut self, v: u32) -> Self {
        self.0.extend_from_slice(&v.to_le_bytes());
        self
    }
    fn f64(mut self, v: f64) -> Self {
        self.0.extend_from_slice(&v.to_bits().to_le_bytes());
        self
    }
    /// A flag word, then the value (0.0 when absent).
    fn optional(self, v: Option<f64>) -> Self {
        self.u32(u32::from(v.is_some())).f64(v.unwrap_or(0.0))
    }
    fn count(self, n: usize) -> Self {
        // Frames are far below 4 GiB (MAX_FRAME), so a count always fits.
        self.u32(u32::try_from(n).unwrap_or(u32::MAX))
    }
    fn u32s(self, vs: &[u32]) -> Self {
        vs.iter().fold(self.count(vs.len()), |e, &v| e.u32(v))
    }
    fn f64s(self, vs: &[f64]) -> Self {
        vs.iter().fold(self.count(vs.len()), |e, &v| e.f64(v))
    }
    fn i32s(self, vs: &[i32]) -> Self {
        vs.iter().fold(self.count(vs.len()), |e, &v| {
            e.u32(u32::from_le_bytes(v.to_le_bytes()))
        })
    }
    fn bools(mut self, vs: &[bool]) -> Self {
        self = self.count(vs.len());
        self.0.extend(vs.iter().map(|&b| u8::from(b)));
        self
    }
    fn str(mut self, s: &str) -> Self {
        self = self.count(s.len());
        self.0.extend_from_slice(s.as_bytes());
        self
    }
}

fn invalid(what: impl Into<String>) -> io::Error {
    io::Error::new(io::ErrorKind::InvalidData, what.into())
}

/// Reads one payload, refusing anything short, long or out of range.
struct Decoder<'a>(&'a [u8]);

impl<'a> Decoder<'a> {
    fn take(&mut self, n: usize) -> io::Result<&'a [u8]> {
        if self.0.len() < n {
            return Err(invalid("a truncated message"));
        }
        let (head, rest) = self.0.split_at(n);
        self.0 = rest;
        Ok(head)
    }
    fn u8(&mut self) -> io::Result<u8> {
        Ok(self.take(1)?[0])
    }
    fn u32(&mut self) -> io::Result<u32> {
        let mut b = [0; 4];
        b.copy_from_slice(self.take(4)?);
        Ok(u32::from_le_bytes(b))
    }
    fn f64(&mut self) -> io::Result<f64> {
        let mut b = [0; 8];
        b.copy_from_slice(self.take(8)?);
        Ok(f64::from_bits(u64::from_le_bytes(b)))
    }
    fn optional(&mut self) -> io::Result<Option<f64>> {
        let present = match self.u32()? {
            0 => false,
            1 => true,
            other => return Err(invalid(format!("{other} is not a presence flag"))),
        };
        let value = self.f64()?;
        Ok(present.then_some(value))
    }
    /// A count of elements of `size` bytes, checked against what is left.
    fn count(&mut self, size: usize) -> io::Result<usize> {
        let n = self.u32()? as usize;
        if n.saturating_mul(size) > self.0.len() {
            return Err(invalid(format!("a count of {n} beyond the message's end")));
        }
        Ok(n)
    }
    fn u32s(&mut self) -> io::Result<Vec<u32>> {
        let n = self.count(4)?;
        (0..n).map(|_| self.u32()).collect()
    }
    fn f64s(&mut self) -> io::Result<Vec<f64>> {
        let n = self.count(8)?;
        (0..n).map(|_| self.f64()).collect()
    }
    fn i32s(&mut self) -> io::Result<Vec<i32>> {
        let n = self.count(4)?;
        (0..n)
            .map(|_| self.u32().map(|v| i32::from_le_bytes(v.to_le_bytes())))
            .collect()
    }
    fn bools(&mut self) -> io::Result<Vec<bool>> {
        let n = self.count(1)?;
        self.take(n)?
            .iter()
            .map(|&b| match b {
                0 => Ok(false),
                1 => Ok(true),
                other => Err(invalid(format!("{other} is not a Boolean"))),
            })
            .collect()
    }
    fn str(&mut self) -> io::Result<String> {
        let n = self.count(1)?;
        Ok(String::from_utf8_lossy(self.take(n)?).into_owned())
    }
    fn end<T>(self, value: T) -> io::Result<T> {
        if self.0.is_empty() {
            Ok(value)
        } else {
            Err(invalid(format!("{} bytes after the message", self.0.len())))
        }
    }
}

impl Request {
    pub fn encode(&self) -> Vec<u8> {
        let e = match self {
            Request::SetupExperiment {
                tolerance,
                start,
                stop,
            } => Encoder::new(SETUP_EXPERIMENT)
                .optional(*tolerance)
                .f64(*start)
                .optional(*stop),
            Request::EnterInitializationMode => Encoder::new(ENTER_INITIALIZATION_MODE),
            Request::ExitInitializationMode => Encoder::new(EXIT_INITIALIZATION_MODE),
            Request::SetReal { vrs, values } => Encoder::new(SET_REAL).u32s(vrs).f64s(values),
            Request::GetReal { vrs } => Encoder::new(GET_REAL).u32s(vrs),
            Request::SetInteger { vrs, values } => Encoder::new(SET_INTEGER).u32s(vrs).i32s(values),
            Request::GetInteger { vrs } => Encoder::new(GET_INTEGER).u32s(vrs),
            Request::SetBoolean { vrs, values } => {
                Encoder::new(SET_BOOLEAN).u32s(vrs).bools(values)
            }
            Request::GetBoolean { vrs } => Encoder::new(GET_BOOLEAN).u32s(vrs),
            Request::DoStep { time, step } => Encoder::new(DO_STEP).f64(*time).f64(*step),
            Request::Terminate => Encoder::new(TERMINATE),
        };
        e.0
    }

    pub fn decode(payload: &[u8]) -> io::Result<Request> {
        let mut d = Decoder(payload);
        let request = match d.u8()? {
            SETUP_EXPERIMENT => Request::SetupExperiment {
                tolerance: d.optional()?,
                start: d.f64()?,
                stop: d.optional()?,
            },
            ENTER_INITIALIZATION_MODE => Request::EnterInitializationMode,
            EXIT_INITIALIZATION_MODE => Request::ExitInitializationMode,
            SET_REAL => Request::SetReal {
                vrs: d.u32s()?,
                values: d.f64s()?,
            },
            GET_REAL => Request::GetReal { vrs: d.u32s()? },
            SET_INTEGER => Request::SetInteger {
                vrs: d.u32s()?,
                values: d.i32s()?,
            },
            GET_INTEGER => Request::GetInteger { vrs: d.u32s()? },
            SET_BOOLEAN => Request::SetBoolean {
                vrs: d.u32s()?,
                values: d.bools()?,
            },
            GET_BOOLEAN => Request::GetBoolean { vrs: d.u32s()? },
            DO_STEP => Request::DoStep {
                time: d.f64()?,
                step: d.f64()?,
            },
            TERMINATE => Request::Terminate,
            other => return Err(invalid(format!("unknown request {other}"))),
        };
        d.end(request)
    }
}

impl Reply {
    fn failed(e: SlaveError) -> Reply {
        Reply::Failed {
            status: e.status,
            message: e.message,
        }
    }

    pub fn encode(&self) -> Vec<u8> {
        let e = match self {
            Reply::Done => Encoder::new(DONE),
            Reply::Reals(v) => Encoder::new(REALS).f64s(v),
            Reply::Integers(v) => Encoder::new(INTEGERS).i32s(v),
            Reply::Booleans(v) => Encoder::new(BOOLEANS).bools(v),
            Reply::Terminated { time } => Encoder::new(TERMINATED).optional(*time),
            Reply::Failed { status, message } => Encoder::new(FAILED).str(status).str(message),
        };
        e.0
    }

    pub fn decode(payload: &[u8]) -> io::Result<Reply> {
        let mut d = Decoder(payload);
        let reply = match d.u8()? {
            DONE => Reply::Done,
            REALS => Reply::Reals(d.f64s()?),
            INTEGERS => Reply::Integers(d.i32s()?),
            BOOLEANS => Reply::Booleans(d.bools()?),
            TERMINATED => Reply::Terminated {
                time: d.optional()?,
            },
            FAILED => Reply::Failed {
                status: d.str()?,
                message: d.str()?,
            },
            other => return Err(invalid(format!("unknown reply {other}"))),
        };
        d.end(reply)
    }
}

/// Writes one frame in a single `write_all`, so that an unbuffered pipe gets it whole.
pub fn write_frame(out: &mut impl Write, payload: &[u8]) -> io::Result<()> {
    let n = u32::try_from(payload.len())
        .ok()
        .filter(|&n| n as usize <= MAX_FRAME)
        .ok_or_else(|| invalid(format!("a message of {} bytes", payload.len())))?;
    let mut frame = Vec::with_capacity(4 + payload.len());
    frame.extend_from_slice(&n.to_le_bytes());
    frame.extend_from_slice(payload);
    out.write_all(&frame)?;
    out.flush()
}

/// The next frame's payload, or `None` at a clean end of input (between frames).
pub fn read_frame(input: &mut impl Read) -> io::Result<Option<Vec<u8>>> {
    let mut length = [0u8; 4];
    let mut got = 0;
    while got < 4 {
        match input.read(&mut length[got..]) {
            Ok(0) if got == 0 => return Ok(None),
            Ok(0) => return Err(io::ErrorKind::UnexpectedEof.into()),
            Ok(n) => got += n,
            Err(e) if e.kind() == io::ErrorKind::Interrupted => {}
            Err(e) => return Err(e),
        }
    }
    let n = u32::from_le_bytes(length) as usize;
    if n > MAX_FRAME {
        return Err(invalid(format!("a frame of {n} bytes")));
    }
    let mut payload = vec![0; n];
    input.read_exact(&mut payload)?;
    Ok(Some(payload))
}

/// Runs one request on `slave`.
pub fn answer(slave: &mut dyn Slave, request: Request) -> Reply {
    let done = |r: Result<(), SlaveError>| r.map_or_else(Reply::failed, |()| Reply::Done);
    match request {
        Request::SetupExperiment {
            tolerance,
            start,
            stop,
        } => done(slave.setup_experiment(tolerance, start, stop)),
        Request::EnterInitializationMode => done(slave.enter_initialization_mode()),
        Request::ExitInitializationMode => done(slave.exit_initialization_mode()),
        Request::SetReal { vrs, values } => done(slave.set_real(&vrs, &values)),
        Request::SetInteger { vrs, values } => done(slave.set_integer(&vrs, &values)),
        Request::SetBoolean { vrs, values } => done(slave.set_boolean(&vrs, &values)),
        Request::GetReal { vrs } => {
            let mut values = vec![0.0; vrs.len()];
            match slave.get_real(&vrs, &mut values) {
                Ok(()) => Reply::Reals(values),
                Err(e) => Reply::failed(e),
            }
        }
        Request::GetInteger { vrs } => {
            let mut values = vec![0; vrs.len()];
            match slave.get_integer(&vrs, &mut values) {
                Ok(()) => Reply::Integers(values),
                Err(e) => Reply::failed(e),
            }
        }
        Request::GetBoolean { vrs } => {
            let mut values = vec![false; vrs.len()];
            match slave.get_boolean(&vrs, &mut values) {
                Ok(()) => Reply::Booleans(values),
                Err(e) => Reply::failed(e),
            }
        }
        Request::DoStep { time, step } => match slave.do_step(time, step) {
            Ok(StepOutcome::Complete) => Reply::Done,
            Ok(StepOutcome::Terminated { time }) => Reply::Terminated { time },
            Err(e) => Reply::failed(e),
        },
        Request::Terminate => done(slave.terminate()),
    }
}

/// Answers requests from `input` on `output` until `input` ends.
pub fn serve(
    slave: &mut dyn Slave,
    input: &mut impl Read,
    output: &mut impl Write,
) -> io::Result<()> {
    while let Some(payload) = read_frame(input)? {
        let reply = answer(slave, Request::decode(&payload)?);
        write_frame(output, &reply.encode())?;
    }
    Ok(())
}

fn hello(reply: &Reply) -> Vec<u8> {
    let mut payload = MAGIC.to_vec();
    payload.extend(reply.encode());
    payload
}

extern "C" {
    // POSIX, from the C library std links anyway.
    fn dup(fd: c_int) -> c_int;
    fn dup2(from: c_int, to: c_int) -> c_int;
}

/// The protocol's output: the original stdout, moved to a new descriptor, with descriptor 1
/// pointed at stderr. An FMU that prints (many C FMUs do) then writes to the log instead of
/// into the middle of a reply.
fn take_stdout() -> io::Result<File> {
    // SAFETY: descriptor calls on this process's own standard descriptors; nothing has been
    // written to stdout yet, so no buffered output is redirected by mistake.
    let fd = unsafe { dup(1) };
    if fd < 0 {
        return Err(io::Error::last_os_error());
    }
    // SAFETY: as above.
    if unsafe { dup2(2, 1) } < 0 {
        return Err(io::Error::last_os_error());
    }
    // SAFETY: `fd` was just created by dup and belongs to nothing else.
    Ok(unsafe { File::from_raw_fd(fd) })
}

/// Ends this process when its parent is gone. A master killed by SIGKILL cannot kill its
/// children; one that is blocked in a hung FMU would never see its stdin close, so it
/// looks for being orphaned instead.
fn exit_with_parent() {
    let parent = std::os::unix::process::parent_id();
    let watch = move || loop {
        std::thread::sleep(Duration::from_millis(200));
        if std::os::unix::process::parent_id() != parent {
            std::process::exit(3);
        }
    };
    // Without the watchdog the host still works; only an orphan could outlive the master.
    let _ = std::thread::Builder::new()
        .name("parent-watch".into())
        .spawn(watch);
}

/// The child's side: loads the FMU at `fmu` (a file or an unpacked directory),
/// instantiates it as `name`, says whether that worked, then serves requests until stdin
/// closes. Errors are for the child's stderr; the master learns of them from its exit.
pub fn host(fmu: &Path, name: &str, options: &InstanceOptions) -> Result<(), String> {
    let mut output = BufWriter::new(take_stdout().map_err(|e| format!("stdout: {e}"))?);
    exit_with_parent();
    let send = |output: &mut BufWriter<File>, reply: Reply| {
        write_frame(output, &hello(&reply)).map_err(|e| format!("cannot answer the master: {e}"))
    };
    // Leniently: the master validated this very FMU before it started the host, and said
    // what it accepted; the host must not refuse what the master agreed to run.
    let lenient = LoadOptions { lenient: true };
    let loaded = Fmu::load_with(fmu, lenient)
        .map_err(|e| e.to_string())
        .and_then(|fmu| {
            let instance = fmu
                .instantiate_any(name, options)
                .map_err(|e| e.to_string())?;
            Ok((fmu, instance))
        });
    let (_fmu, mut instance) = match loaded {
        Ok(loaded) => loaded,
        Err(message) => {
            send(
                &mut output,
                Reply::Failed {
                    status: "not instantiated".into(),
                    message: message.clone(),
                },
            )?;
            return Err(message);
        }
    };
    send(&mut output, Reply::Done)?;
    let stdin = io::stdin();
    serve(&mut instance, &mut stdin.lock(), &mut output)
        .map_err(|e| format!("talking to the master: {e}"))
    // The instance is freed here, before its FMU.
}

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

/// What the reader thread passes on: a payload, the end of the child's output, or why
/// reading failed.
type Incoming = io::Result<Option<Vec<u8>>>;

/// A slave in a child process.
///
/// Every call waits at most the call timeout for its answer. When the child dies or does not
/// answer in time, the call fails saying so, the child is killed, and every later call fails
/// at once: the FMU's state is lost with its process. Dropping closes the child's stdin, on
/// which it frees its instance and exits (it is killed if it does not within the timeout).
pub struct RemoteSlave {
    name: String,
    child: Child,
    stdin: Option<ChildStdin>,
    replies: Receiver<Incoming>,
    timeout: Duration,
    /// Why the child can no longer be called, once that is so.
    gone: Option<String>,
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

/// Signal names for the message; the number is always given too.
fn signal_name(signal: i32) -> Option<&'static str> {
    Some(match signal {
        1 => "SIGHUP",
        2 => "SIGINT",
        3 => "SIGQUIT",
        4 => "SIGILL",
        5 => "SIGTRAP",
        6 => "SIGABRT",
        7 => "SIGBUS",
        8 => "SIGFPE",
        9 => "SIGKILL",
        11 => "SIGSEGV",
        13 => "SIGPIPE",
        15 => "SIGTERM",
        _ => return None,
    })
}

/// "exited with code 3", "was killed by signal 11 (SIGSEGV)".
pub fn describe_exit(status: ExitStatus) -> String {
    match (status.code(), status.signal()) {
        (Some(code), _) => format!("exited with code {code}"),
        (None, Some(signal)) => {
            let name = signal_name(signal).map_or(String::new(), |n| format!(" ({n})"));
            let core = if status.core_dumped() {
                ", core dumped"
            } else {
                ""
            };
            format!("was killed by signal {signal}{name}{core}")
        }
        (None, None) => format!("ended ({status})"),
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
        let mut command = Command::new(host);
        command.arg(HOST_COMMAND).arg(fmu).arg(name);
        if options.logging_on {
            command.arg("--logging-on");
        }
        if options.verbose {
            command.arg("--verbose");
        }
        command
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit())
            // Its own process group: Ctrl-C in a terminal interrupts the master, which
            // stops the run between steps and ends the children itself, rather than
            // killing the children under a master still waiting for their answers.
            .process_group(0);
        let mut child = command.spawn().map_err(|source| IsolationError::Spawn {
            instance: name.to_owned(),
            host: host.display().to_string(),
            source,
        })?;
        let stdin = child.stdin.take();
        let stdout = child.stdout.take();
        let (sender, replies) = mpsc::channel::<Incoming>();
        if let Some(stdout) = stdout {
            // Reading a pipe blocks; the thread turns it into a channel that can be waited
            // on with a timeout. It ends when the child's stdout closes, at the latest
            // when the child is gone.
            let read = move || {
                let mut input = BufReader::new(stdout);
                loop {
                    let incoming = read_frame(&mut input);
                    let last = !matches!(incoming, Ok(Some(_)));
                    if sender.send(incoming).is_err() || last {
                        break;
                    }
                }
            };
            if let Err(source) = std::thread::Builder::new()
                .name(format!("slave {name}"))
                .spawn(read)
            {
                let _ = child.kill();
                let _ = child.wait();
                return Err(IsolationError::Spawn {
                    instance: name.to_owned(),
                    host: host.display().to_string(),
                    source,
                });
            }
        }
        let mut slave = RemoteSlave {
            name: name.to_owned(),
            child,
            stdin,
            replies,
            timeout,
            gone: None,
        };
        let start = |message: String| IsolationError::Start {
            instance: name.to_owned(),
            message,
        };
        match slave.receive("fmi2Instantiate") {
            Ok(payload) => match payload.strip_prefix(MAGIC).map(Reply::decode) {
                Some(Ok(Reply::Done)) => Ok(slave),
                Some(Ok(Reply::Failed { message, .. })) => Err(start(message)),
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

    fn error(&self, call: &'static str, status: &str, message: String) -> SlaveError {
        SlaveError {
            slave: self.name.clone(),
            call,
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

    /// The next payload within the timeout, or the error that ends this slave.
    ///
    /// Waits in slices, so that a SIGINT while an FMU takes long (or hangs) ends the wait
    /// rather than leaving the user to wait out the timeout.
    fn receive(&mut self, call: &'static str) -> Result<Vec<u8>, SlaveError> {
        const SLICE: Duration = Duration::from_millis(100);
        let deadline = Instant::now() + self.timeout;
        let incoming = loop {
            let left = deadline.saturating_duration_since(Instant::now());
            match self.replies.recv_timeout(left.min(SLICE)) {
                Err(RecvTimeoutError::Timeout) if !left.is_zero() => {
                    if let Some(signum) = interrupt::received() {
                        let why = self.abandon(&format!(
                            "interrupted by {} while waiting for the answer",
                            interrupt::signal_name(signum)
                        ));
                        return Err(self.error(call, "nothing", why));
                    }
                }
                other => break other,
            }
        };
        match incoming {
            Ok(Ok(Some(payload))) => Ok(payload),
            Ok(Err(e)) if e.kind() == io::ErrorKind::InvalidData => {
                let why = self.abandon(&format!("its answer is not understood ({e})"));
                Err(self.error(call, "nothing", why))
            }
            Ok(_) | Err(RecvTimeoutError::Disconnected) => Err(self.lost(call)),
            Err(RecvTimeoutError::Timeout) => {
                let why = self.abandon(&format!(
                    "no answer within {} s (the FMU hangs, or needs a longer --call-timeout)",
                    self.timeout.as_secs_f64()
                ));
                Err(self.error(call, "nothing", why))
            }
        }
    }

    /// Sends `request` and returns the child's successful reply.
    fn call(&mut self, call: &'static str, request: &Request) -> Result<Reply, SlaveError> {
        if let Some(why) = &self.gone {
            return Err(self.error(call, "not called", why.clone()));
        }
        let sent = match self.stdin.as_mut() {
            Some(stdin) => write_frame(stdin, &request.encode()),
            None => Err(io::ErrorKind::BrokenPipe.into()),
        };
        if sent.is_err() {
            return Err(self.lost(call));
        }
        let payload = self.receive(call)?;
        match Reply::decode(&payload) {
            Ok(Reply::Failed { status, message }) => Err(self.error(call, &status, message)),
            Ok(reply) => Ok(reply),
            Err(e) => {
                let why = self.abandon(&format!("its answer is not understood ({e})"));
                Err(self.error(call, "nothing", why))
            }
        }
    }

    fn unexpected(&mut self, call: &'static str, reply: &Reply) -> SlaveError {
        let why = self.abandon(&format!("it answered {reply:?}"));
        self.error(call, "a wrong answer", why)
    }

    fn done(&mut self, call: &'static str, request: &Request) -> Result<(), SlaveError> {
        match self.call(call, request)? {
            Reply::Done => Ok(()),
            other => Err(self.unexpected(call, &other)),
        }
    }

    fn check_lengths(
        &self,
        call: &'static str,
        vrs: usize,
        values: usize,
    ) -> Result<(), SlaveError> {
        if vrs == values {
            Ok(())
        } else {
            Err(self.error(
                call,
                "a length mismatch",
                format!("{vrs} value references but {values} values"),
            ))
        }
    }
}

impl Slave for RemoteSlave {
    fn name(&self) -> &str {
        &self.name
    }

    fn setup_experiment(
        &mut self,
        tolerance: Option<f64>,
        start: f64,
        stop: Option<f64>,
    ) -> Result<(), SlaveError> {
        self.done(
            "fmi2SetupExperiment",
            &Request::SetupExperiment {
                tolerance,
                start,
                stop,
            },
        )
    }

    fn enter_initialization_mode(&mut self) -> Result<(), SlaveError> {
        self.done(
            "fmi2EnterInitializationMode",
            &Request::EnterInitializationMode,
        )
    }

    fn exit_initialization_mode(&mut self) -> Result<(), SlaveError> {
        self.done(
            "fmi2ExitInitializationMode",
            &Request::ExitInitializationMode,
        )
    }

    fn set_real(&mut self, vrs: &[u32], values: &[f64]) -> Result<(), SlaveError> {
        const CALL: &str = "fmi2SetReal";
        self.check_lengths(CALL, vrs.len(), values.len())?;
        let request = Request::SetReal {
            vrs: vrs.to_vec(),
            values: values.to_vec(),
        };
        self.done(CALL, &request)
    }

    fn get_real(&mut self, vrs: &[u32], values: &mut [f64]) -> Result<(), SlaveError> {
        const CALL: &str = "fmi2GetReal";
        self.check_lengths(CALL, vrs.len(), values.len())?;
        match self.call(CALL, &Request::GetReal { vrs: vrs.to_vec() })? {
            Reply::Reals(got) if got.len() == values.len() => {
                values.copy_from_slice(&got);
                Ok(())
            }
            other => Err(self.unexpected(CALL, &other)),
        }
    }

    fn set_integer(&mut self, vrs: &[u32], values: &[i32]) -> Result<(), SlaveError> {
        const CALL: &str = "fmi2SetInteger";
        self.check_lengths(CALL, vrs.len(), values.len())?;
        let request = Request::SetInteger {
            vrs: vrs.to_vec(),
            values: values.to_vec(),
        };
        self.done(CALL, &request)
    }

    fn get_integer(&mut self, vrs: &[u32], values: &mut [i32]) -> Result<(), SlaveError> {
        const CALL: &str = "fmi2GetInteger";
        self.check_lengths(CALL, vrs.len(), values.len())?;
        match self.call(CALL, &Request::GetInteger { vrs: vrs.to_vec() })? {
            Reply::Integers(got) if got.len() == values.len() => {
                values.copy_from_slice(&got);
                Ok(())
            }
            other => Err(self.unexpected(CALL, &other)),
        }
    }

    fn set_boolean(&mut self, vrs: &[u32], values: &[bool]) -> Result<(), SlaveError> {
        const CALL: &str = "fmi2SetBoolean";
        self.check_lengths(CALL, vrs.len(), values.len())?;
        let request = Request::SetBoolean {
            vrs: vrs.to_vec(),
            values: values.to_vec(),
        };
        self.done(CALL, &request)
    }

    fn get_boolean(&mut self, vrs: &[u32], values: &mut [bool]) -> Result<(), SlaveError> {
        const CALL: &str = "fmi2GetBoolean";
        self.check_lengths(CALL, vrs.len(), values.len())?;
        match self.call(CALL, &Request::GetBoolean { vrs: vrs.to_vec() })? {
            Reply::Booleans(got) if got.len() == values.len() => {
                values.copy_from_slice(&got);
                Ok(())
            }
            other => Err(self.unexpected(CALL, &other)),
        }
    }

    fn do_step(&mut self, time: f64, step: f64) -> Result<StepOutcome, SlaveError> {
        const CALL: &str = "fmi2DoStep";
        match self.call(CALL, &Request::DoStep { time, step })? {
            Reply::Done => Ok(StepOutcome::Complete),
            Reply::Terminated { time } => Ok(StepOutcome::Terminated { time }),
            other => Err(self.unexpected(CALL, &other)),
        }
    }

    fn terminate(&mut self) -> Result<(), SlaveError> {
        self.done("fmi2Terminate", &Request::Terminate)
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

#[cfg(test)]
mod tests {
    use super::*;
    use std::io::Cursor;

    fn every_request() -> Vec<Request> {
        vec![
            Request::SetupExperiment {
                tolerance: Some(1e-6),
                start: -0.0,
                stop: Some(f64::MAX),
            },
            Request::SetupExperiment {
                tolerance: None,
                start: 1.5,
                stop: None,
            },
            Request::EnterInitializationMode,
            Request::ExitInitializationMode,
            Request::SetReal {
                vrs: vec![0, u32::MAX, 7],
                // NaN with a payload, a subnormal and negative zero must cross unchanged.
                values: vec![f64::from_bits(0x7ff8_dead_beef_0001), 5e-324, -0.0],
            },
            Request::GetReal { vrs: vec![] },
            Request::SetInteger {
                vrs: vec![3, 4],
                values: vec![i32::MIN, -1],
            },
            Request::GetInteger { vrs: vec![9] },
            Request::SetBoolean {
                vrs: vec![1, 2],
                values: vec![true, false],
            },
            Request::GetBoolean { vrs: vec![1, 2] },
            Request::DoStep {
                time: 0.1 + 0.2,
                step: 1e-3,
            },
            Request::Terminate,
        ]
    }

    fn bits(r: &Request) -> Vec<u8> {
        r.encode()
    }

    #[test]
    fn every_request_survives_encoding_bit_for_bit() {
        for request in every_request() {
            let decoded = Request::decode(&request.encode()).unwrap();
            // Compared as encodings, since NaN != NaN as a value.
            assert_eq!(bits(&decoded), bits(&request), "{request:?}");
            assert_eq!(format!("{decoded:?}"), format!("{request:?}"));
        }
    }

    #[test]
    fn every_reply_survives_encoding() {
        let replies = [
            Reply::Done,
            Reply::Reals(vec![f64::NEG_INFINITY, 1.0 / 3.0]),
            Reply::Integers(vec![i32::MAX, 0]),
            Reply::Booleans(vec![false, true, true]),
            Reply::Terminated { time: Some(9.0) },
            Reply::Terminated { time: None },
            Reply::Failed {
                status: "fmi2Error".into(),
                message: "u = NaN; ünïcode".into(),
            },
        ];
        for reply in replies {
            assert_eq!(Reply::decode(&reply.encode()).unwrap(), reply);
        }
    }

    #[test]
    fn malformed_payloads_are_refused() {
        let good = Request::SetReal {
            vrs: vec![1, 2],
            values: vec![1.0, 2.0],
        }
        .encode();
        for cut in 0..good.len() {
            assert!(Request::decode(&good[..cut]).is_err(), "cut at {cut}");
        }
        let mut long = good.clone();
        long.push(0);
        assert!(Request::decode(&long).is_err());
        assert!(Request::decode(&[99]).is_err());
        assert!(Reply::decode(&[BOOLEANS, 1, 0, 0, 0, 2]).is_err());
        // A count that claims more than the message holds allocates nothing.
        assert!(Request::decode(&[GET_REAL, 0xff, 0xff, 0xff, 0xff]).is_err());
    }

    #[test]
    fn frames_split_a_stream_and_end_cleanly() {
        let mut stream = Vec::new();
        write_frame(&mut stream, b"one").unwrap();
        write_frame(&mut stream, b"").unwrap();
        let mut input = Cursor::new(stream.clone());
        assert_eq!(read_frame(&mut input).unwrap().unwrap(), b"one");
        assert_eq!(read_frame(&mut input).unwrap().unwrap(), b"");
        assert!(read_frame(&mut input).unwrap().is_none());
        // A stream cut inside a frame is an error, not a clean end.
        let mut cut = Cursor::new(stream[..5].to_vec());
        assert!(read_frame(&mut cut).is_err());
        let mut huge = Cursor::new(u32::MAX.to_le_bytes().to_vec());
        assert!(read_frame(&mut huge).is_err());
    }

    /// Remembers its calls; `do_step` fails at t >= 1.
    #[derive(Default)]
    struct Recorder {
        calls: Vec<String>,
        real: f64,
    }

    impl Slave for Recorder {
        fn name(&self) -> &str {
            "rec"
        }
        fn setup_experiment(
            &mut self,
            tolerance: Option<f64>,
            start: f64,
            stop: Option<f64>,
        ) -> Result<(), SlaveError> {
            self.calls
                .push(format!("setup {tolerance:?} {start} {stop:?}"));
            Ok(())
        }
        fn enter_initialization_mode(&mut self) -> Result<(), SlaveError> {
            self.calls.push("enter".into());
            Ok(())
        }
        fn exit_initialization_mode(&mut self) -> Result<(), SlaveError> {
            self.calls.push("exit".into());
            Ok(())
        }
        fn set_real(&mut self, vrs: &[u32], values: &[f64]) -> Result<(), SlaveError> {
            self.calls.push(format!("set_real {vrs:?}"));
            self.real = values[0];
            Ok(())
        }
        fn get_real(&mut self, _: &[u32], values: &mut [f64]) -> Result<(), SlaveError> {
            values.fill(self.real);
            Ok(())
        }
        fn set_integer(&mut self, _: &[u32], _: &[i32]) -> Result<(), SlaveError> {
            Ok(())
        }
        fn get_integer(&mut self, _: &[u32], values: &mut [i32]) -> Result<(), SlaveError> {
            values.fill(-7);
            Ok(())
        }
        fn set_boolean(&mut self, _: &[u32], _: &[bool]) -> Result<(), SlaveError> {
            Ok(())
        }
        fn get_boolean(&mut self, _: &[u32], values: &mut [bool]) -> Result<(), SlaveError> {
            values.fill(true);
            Ok(())
        }
        fn do_step(&mut self, t: f64, _: f64) -> Result<StepOutcome, SlaveError> {
            if t == 0.75 {
                return Ok(StepOutcome::Terminated { time: Some(0.8) });
            }
            if t >= 1.0 {
                return Err(SlaveError {
                    slave: "rec".into(),
                    call: "fmi2DoStep",
                    status: "fmi2Discard".into(),
                    message: format!("too late: {t}"),
                });
            }
            Ok(StepOutcome::Complete)
        }
        fn terminate(&mut self) -> Result<(), SlaveError> {
            self.calls.push("terminate".into());
            Ok(())
        }
    }

    #[test]
    fn the_server_answers_each_request_in_order() {
        let requests = [
            Request::SetupExperiment {
                tolerance: Some(1e-8),
                start: 0.0,
                stop: Some(2.0),
            },
            Request::SetReal {
                vrs: vec![5],
                values: vec![f64::from_bits(0x7ff0_0000_0000_0001)],
            },
            Request::GetReal { vrs: vec![5, 6] },
            Request::GetInteger { vrs: vec![1] },
            Request::GetBoolean { vrs: vec![1, 2] },
            Request::DoStep {
                time: 0.5,
                step: 0.25,
            },
            Request::DoStep {
                time: 0.75,
                step: 0.25,
            },
            Request::DoStep {
                time: 1.0,
                step: 0.5,
            },
            Request::Terminate,
        ];
        let mut input = Vec::new();
        for r in &requests {
            write_frame(&mut input, &r.encode()).unwrap();
        }
        let mut slave = Recorder::default();
        let mut output = Vec::new();
        serve(&mut slave, &mut Cursor::new(input), &mut output).unwrap();

        let mut replies = Vec::new();
        let mut stream = Cursor::new(output);
        while let Some(p) = read_frame(&mut stream).unwrap() {
            replies.push(Reply::decode(&p).unwrap());
        }
        assert_eq!(replies.len(), requests.len());
        assert_eq!(replies[0], Reply::Done);
        // The signalling NaN's bits come back as they went in.
        let Reply::Reals(got) = &replies[2] else {
            panic!("{:?}", replies[2])
        };
        assert_eq!(
            got.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
            vec![0x7ff0_0000_0000_0001; 2]
        );
        assert_eq!(replies[3], Reply::Integers(vec![-7]));
        assert_eq!(replies[4], Reply::Booleans(vec![true, true]));
        assert_eq!(replies[5], Reply::Done);
        // A normal end crosses with its time; a failure with its status.
        assert_eq!(replies[6], Reply::Terminated { time: Some(0.8) });
        assert_eq!(
            replies[7],
            Reply::Failed {
                status: "fmi2Discard".into(),
                message: "too late: 1".into()
            }
        );
        assert_eq!(
            slave.calls,
            ["setup Some(1e-8) 0 Some(2.0)", "set_real [5]", "terminate"]
        );
    }

    #[test]
    fn a_garbled_request_stops_the_server() {
        let mut input = Vec::new();
        write_frame(&mut input, &[200]).unwrap();
        let err = serve(
            &mut Recorder::default(),
            &mut Cursor::new(input),
            &mut Vec::new(),
        )
        .unwrap_err();
        assert_eq!(err.kind(), io::ErrorKind::InvalidData);
    }

    #[test]
    fn exit_statuses_are_described_with_the_signal() {
        use std::os::unix::process::ExitStatusExt;
        // Wait statuses: signal number in the low bits, exit code in the second byte.
        assert_eq!(
            describe_exit(ExitStatus::from_raw(11)),
            "was killed by signal 11 (SIGSEGV)"
        );
        assert_eq!(
            describe_exit(ExitStatus::from_raw(0x80 | 6)),
            "was killed by signal 6 (SIGABRT), core dumped"
        );
        assert_eq!(
            describe_exit(ExitStatus::from_raw(3 << 8)),
            "exited with code 3"
        );
        assert_eq!(
            describe_exit(ExitStatus::from_raw(40)),
            "was killed by signal 40"
        );
    }
}
