//! Each FMU in a child process of its own, so that one that crashes or hangs takes down or
//! blocks only its process: the master sees the crash (the child's exit status) or the hang
//! (no answer within a per-call timeout), kills the child, and reports which slave, which
//! call and, through the algorithm, at what time.
//!
//! The child is the `cosim` binary itself, run as `cosim slave-host FMU_DIR NAME`
//! ([`host`]): it loads the FMU, instantiates it and answers requests. Its stderr is the
//! master's, so the FMU's log goes where it goes in-process. The protocol is small and private to one build of `cosim` (the binary talks
//! to itself): frames of a little-endian `u32` length and a payload, the payload a tag byte
//! and the call's arguments. A request is one [`Slave`] method; every `f64` crosses as its
//! bit pattern, so an isolated run is bit for bit the in-process run.
//!
//! The frames go through shared memory ([`shm`]), two rings the master maps and passes to
//! the child; the child's stdin and stdout stay, to wake a side that sleeps (one byte) and
//! to tell of the other's end: the master closes the child's stdin when it is done, and
//! the child's death closes its stdout, which ends the master's wait at once. A side that
//! waits first spins for a few microseconds, then looks between yields of its core (on
//! two cores, the master and two slaves take turns that way), and sleeps on its pipe only
//! when nothing came for longer: a wake-up through a pipe costs tens of microseconds on a
//! virtual machine, a turn a few.
//!
//! A round trip still costs process switches, far more than an FMI call, so the master
//! sends a communication step's calls on one slave together: the inputs it holds back
//! ([`Slave::hold_sets`]), the step, and the reads of the outputs that followed the
//! previous step, in one write. A request flagged as a continuation runs only if the one
//! before it in its batch succeeded, so the FMU sees the calls it would see in-process
//! and stops at the same failing one. The child answers each request as soon as it
//! returns, so that when the next one crashes or hangs the master knows which call it was.
//!
//! [`RemoteSlave`] is the master's side and implements [`Slave`]; the coupling algorithm
//! does not know the difference.

use std::borrow::Cow;
use std::collections::VecDeque;
use std::ffi::{c_int, c_ulong};
use std::fs::File;
use std::io::{self, BufWriter, Read, Write};
use std::ops::Range;
use std::os::fd::{AsRawFd, FromRawFd, OwnedFd, RawFd};
use std::os::unix::process::{CommandExt, ExitStatusExt};
use std::path::Path;
use std::process::{Child, ChildStdin, ChildStdout, Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

use thiserror::Error;

use crate::importer::{Fmu, InstanceOptions, LoadOptions};
use crate::interrupt;
use crate::slave::{Slave, SlaveError, StepOutcome};
use crate::system::Carrier;

mod shm;

/// The hidden `cosim` subcommand that runs [`host`].
pub const HOST_COMMAND: &str = "slave-host";

/// How long the master waits for one answer before it declares the FMU hung.
pub const DEFAULT_CALL_TIMEOUT: Duration = Duration::from_secs(10);

/// The first bytes the child sends: it is a `cosim` slave host speaking this protocol
/// (and not, say, an FMU that printed to stdout before the host could protect it).
const MAGIC: &[u8; 8] = b"cosim\0\x04\0";

/// The environment variable that gives the child the descriptor of the shared memory
/// ([`shm`]) the master made for it.
const SHM_ENV: &str = "COSIM_SLAVE_SHM";

// The capabilities the child's first answer carries after [`MAGIC`], as bits of one byte:
// [`Slave::can_interpolate_inputs`] and [`Slave::can_save_state`] take `&self`, so the
// master must know them without asking.
const CAN_INTERPOLATE_INPUTS: u8 = 1;
const CAN_SAVE_STATE: u8 = 2;
/// [`Slave::max_output_derivative_order`], at most 3, in bits 2 and 3.
const OUTPUT_DERIVATIVE_ORDER_SHIFT: u8 = 2;

/// Larger frames are garbage, not a request: refuse them rather than allocate.
const MAX_FRAME: usize = 1 << 26;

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
    /// Not called, because the request before it in its batch failed or was not called.
    Skipped,
}

/// Appends to one payload.
struct Encoder<'a>(&'a mut Vec<u8>);

impl Encoder<'_> {
    fn u8(&mut self, v: u8) {
        self.0.push(v);
    }
    fn u32(&mut self, v: u32) {
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    fn f64(&mut self, v: f64) {
        self.0.extend_from_slice(&v.to_bits().to_le_bytes());
    }
    /// A flag word, then the value (0.0 when absent).
    fn optional(&mut self, v: Option<f64>) {
        self.u32(u32::from(v.is_some()));
        self.f64(v.unwrap_or(0.0));
    }
    fn count(&mut self, n: usize) {
        // Frames are far below 4 GiB (MAX_FRAME), so a count always fits.
        self.u32(u32::try_from(n).unwrap_or(u32::MAX));
    }
    fn u32s(&mut self, vs: &[u32]) {
        self.count(vs.len());
        for &v in vs {
            self.u32(v);
        }
    }
    fn f64s(&mut self, vs: &[f64]) {
        self.count(vs.len());
        for &v in vs {
            self.f64(v);
        }
    }
    fn i32s(&mut self, vs: &[i32]) {
        self.count(vs.len());
        for &v in vs {
            self.0.extend_from_slice(&v.to_le_bytes());
        }
    }
    fn bools(&mut self, vs: &[bool]) {
        self.count(vs.len());
        self.0.extend(vs.iter().map(|&b| u8::from(b)));
    }
    fn str(&mut self, s: &str) {
        self.count(s.len());
        self.0.extend_from_slice(s.as_bytes());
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
        self.take(n)?.iter().map(|&b| boolean(b)).collect()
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

fn boolean(b: u8) -> io::Result<bool> {
    match b {
        0 => Ok(false),
        1 => Ok(true),
        other => Err(invalid(format!("{other} is not a Boolean"))),
    }
}

// Request tags, one per variant of [`Request`].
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
const SET_REAL_INPUT_DERIVATIVES: u8 = 12;
const SAVE_STATE: u8 = 13;
const RESTORE_STATE: u8 = 14;
const GET_REAL_OUTPUT_DERIVATIVES: u8 = 15;
const RESET: u8 = 16;
/// Or'ed into a request's tag: run it only if the request before it succeeded.
const CONTINUES: u8 = 0x80;

// Reply tags.
const DONE: u8 = 0;
const FAILED: u8 = 1;
const REALS: u8 = 2;
const INTEGERS: u8 = 3;
const BOOLEANS: u8 = 4;
const TERMINATED: u8 = 5;
const SKIPPED: u8 = 6;

/// One [`Slave`] call. The master encodes it over the caller's arrays, borrowed, so that a
/// step's calls allocate nothing; the child decodes it into arrays of its own.
#[derive(Clone, Debug, PartialEq)]
pub enum Request<'a> {
    SetupExperiment {
        tolerance: Option<f64>,
        start: f64,
        stop: Option<f64>,
    },
    EnterInitializationMode,
    ExitInitializationMode,
    SetReal {
        vrs: Cow<'a, [u32]>,
        values: Cow<'a, [f64]>,
    },
    GetReal {
        vrs: Cow<'a, [u32]>,
    },
    SetInteger {
        vrs: Cow<'a, [u32]>,
        values: Cow<'a, [i32]>,
    },
    GetInteger {
        vrs: Cow<'a, [u32]>,
    },
    SetBoolean {
        vrs: Cow<'a, [u32]>,
        values: Cow<'a, [bool]>,
    },
    GetBoolean {
        vrs: Cow<'a, [u32]>,
    },
    DoStep {
        time: f64,
        step: f64,
    },
    Terminate,
    Reset,
    SetRealInputDerivatives {
        vrs: Cow<'a, [u32]>,
        orders: Cow<'a, [i32]>,
        values: Cow<'a, [f64]>,
    },
    SaveState,
    RestoreState,
    GetRealOutputDerivatives {
        vrs: Cow<'a, [u32]>,
        orders: Cow<'a, [i32]>,
    },
}

impl<'a> Request<'a> {
    /// The read of `vrs` of one carrier.
    pub fn get(carrier: Carrier, vrs: &'a [u32]) -> Request<'a> {
        let vrs = Cow::Borrowed(vrs);
        match carrier {
            Carrier::Real => Request::GetReal { vrs },
            Carrier::Integer => Request::GetInteger { vrs },
            Carrier::Boolean => Request::GetBoolean { vrs },
        }
    }

    /// The FMI call it stands for, which the master names when it fails.
    pub fn call(&self) -> &'static str {
        match self {
            Request::SetupExperiment { .. } => "fmi2SetupExperiment",
            Request::EnterInitializationMode => "fmi2EnterInitializationMode",
            Request::ExitInitializationMode => "fmi2ExitInitializationMode",
            Request::SetReal { .. } => "fmi2SetReal",
            Request::GetReal { .. } => "fmi2GetReal",
            Request::SetInteger { .. } => "fmi2SetInteger",
            Request::GetInteger { .. } => "fmi2GetInteger",
            Request::SetBoolean { .. } => "fmi2SetBoolean",
            Request::GetBoolean { .. } => "fmi2GetBoolean",
            Request::DoStep { .. } => "fmi2DoStep",
            Request::Terminate => "fmi2Terminate",
            Request::Reset => "fmi2Reset",
            Request::SetRealInputDerivatives { .. } => "fmi2SetRealInputDerivatives",
            Request::SaveState => "fmi2GetFMUstate",
            Request::RestoreState => "fmi2SetFMUstate",
            Request::GetRealOutputDerivatives { .. } => "fmi2GetRealOutputDerivatives",
        }
    }

    fn tag(&self) -> u8 {
        match self {
            Request::SetupExperiment { .. } => SETUP_EXPERIMENT,
            Request::EnterInitializationMode => ENTER_INITIALIZATION_MODE,
            Request::ExitInitializationMode => EXIT_INITIALIZATION_MODE,
            Request::SetReal { .. } => SET_REAL,
            Request::GetReal { .. } => GET_REAL,
            Request::SetInteger { .. } => SET_INTEGER,
            Request::GetInteger { .. } => GET_INTEGER,
            Request::SetBoolean { .. } => SET_BOOLEAN,
            Request::GetBoolean { .. } => GET_BOOLEAN,
            Request::DoStep { .. } => DO_STEP,
            Request::Terminate => TERMINATE,
            Request::Reset => RESET,
            Request::SetRealInputDerivatives { .. } => SET_REAL_INPUT_DERIVATIVES,
            Request::SaveState => SAVE_STATE,
            Request::RestoreState => RESTORE_STATE,
            Request::GetRealOutputDerivatives { .. } => GET_REAL_OUTPUT_DERIVATIVES,
        }
    }

    /// Appends the payload, its tag flagged as a continuation when `continues`.
    fn encode_into(&self, out: &mut Vec<u8>, continues: bool) {
        let flag = if continues { CONTINUES } else { 0 };
        let mut e = Encoder(out);
        e.u8(self.tag() | flag);
        match self {
            Request::SetupExperiment {
                tolerance,
                start,
                stop,
            } => {
                e.optional(*tolerance);
                e.f64(*start);
                e.optional(*stop);
            }
            Request::EnterInitializationMode
            | Request::ExitInitializationMode
            | Request::Terminate
            | Request::Reset
            | Request::SaveState
            | Request::RestoreState => {}
            Request::SetReal { vrs, values } => {
                e.u32s(vrs);
                e.f64s(values);
            }
            Request::GetReal { vrs }
            | Request::GetInteger { vrs }
            | Request::GetBoolean { vrs } => e.u32s(vrs),
            Request::SetInteger { vrs, values } => {
                e.u32s(vrs);
                e.i32s(values);
            }
            Request::SetBoolean { vrs, values } => {
                e.u32s(vrs);
                e.bools(values);
            }
            Request::DoStep { time, step } => {
                e.f64(*time);
                e.f64(*step);
            }
            Request::SetRealInputDerivatives {
                vrs,
                orders,
                values,
            } => {
                e.u32s(vrs);
                e.i32s(orders);
                e.f64s(values);
            }
            Request::GetRealOutputDerivatives { vrs, orders } => {
                e.u32s(vrs);
                e.i32s(orders);
            }
        }
    }

    /// The payload of a request that starts a batch.
    pub fn encode(&self) -> Vec<u8> {
        let mut out = Vec::new();
        self.encode_into(&mut out, false);
        out
    }

    /// The payload of a request that runs only if the one before it succeeded.
    pub fn encode_continuing(&self) -> Vec<u8> {
        let mut out = Vec::new();
        self.encode_into(&mut out, true);
        out
    }

    pub fn decode(payload: &[u8]) -> io::Result<Request<'static>> {
        Request::decode_flagged(payload).map(|(_, request)| request)
    }

    /// The request and whether it continues the one before it.
    pub fn decode_flagged(payload: &[u8]) -> io::Result<(bool, Request<'static>)> {
        let mut d = Decoder(payload);
        let tag = d.u8()?;
        let request = match tag & !CONTINUES {
            SETUP_EXPERIMENT => Request::SetupExperiment {
                tolerance: d.optional()?,
                start: d.f64()?,
                stop: d.optional()?,
            },
            ENTER_INITIALIZATION_MODE => Request::EnterInitializationMode,
            EXIT_INITIALIZATION_MODE => Request::ExitInitializationMode,
            SET_REAL => Request::SetReal {
                vrs: d.u32s()?.into(),
                values: d.f64s()?.into(),
            },
            GET_REAL => Request::GetReal {
                vrs: d.u32s()?.into(),
            },
            SET_INTEGER => Request::SetInteger {
                vrs: d.u32s()?.into(),
                values: d.i32s()?.into(),
            },
            GET_INTEGER => Request::GetInteger {
                vrs: d.u32s()?.into(),
            },
            SET_BOOLEAN => Request::SetBoolean {
                vrs: d.u32s()?.into(),
                values: d.bools()?.into(),
            },
            GET_BOOLEAN => Request::GetBoolean {
                vrs: d.u32s()?.into(),
            },
            DO_STEP => Request::DoStep {
                time: d.f64()?,
                step: d.f64()?,
            },
            TERMINATE => Request::Terminate,
            RESET => Request::Reset,
            SET_REAL_INPUT_DERIVATIVES => Request::SetRealInputDerivatives {
                vrs: d.u32s()?.into(),
                orders: d.i32s()?.into(),
                values: d.f64s()?.into(),
            },
            SAVE_STATE => Request::SaveState,
            RESTORE_STATE => Request::RestoreState,
            GET_REAL_OUTPUT_DERIVATIVES => Request::GetRealOutputDerivatives {
                vrs: d.u32s()?.into(),
                orders: d.i32s()?.into(),
            },
            other => return Err(invalid(format!("unknown request {other}"))),
        };
        d.end((tag & CONTINUES != 0, request))
    }
}

impl Reply {
    fn failed(e: SlaveError) -> Reply {
        Reply::Failed {
            status: e.status,
            message: e.message,
        }
    }

    fn encode_into(&self, out: &mut Vec<u8>) {
        let mut e = Encoder(out);
        match self {
            Reply::Done => e.u8(DONE),
            Reply::Reals(v) => {
                e.u8(REALS);
                e.f64s(v);
            }
            Reply::Integers(v) => {
                e.u8(INTEGERS);
                e.i32s(v);
            }
            Reply::Booleans(v) => {
                e.u8(BOOLEANS);
                e.bools(v);
            }
            Reply::Terminated { time } => {
                e.u8(TERMINATED);
                e.optional(*time);
            }
            Reply::Failed { status, message } => {
                e.u8(FAILED);
                e.str(status);
                e.str(message);
            }
            Reply::Skipped => e.u8(SKIPPED),
        }
    }

    pub fn encode(&self) -> Vec<u8> {
        let mut out = Vec::new();
        self.encode_into(&mut out);
        out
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
            SKIPPED => Reply::Skipped,
            other => return Err(invalid(format!("unknown reply {other}"))),
        };
        d.end(reply)
    }
}

/// Appends one frame, its payload written by `build`.
fn push_frame(out: &mut Vec<u8>, build: impl FnOnce(&mut Vec<u8>)) -> io::Result<()> {
    let at = out.len();
    out.extend_from_slice(&[0; 4]);
    build(out);
    let n = out.len() - at - 4;
    match u32::try_from(n).ok().filter(|&n| n as usize <= MAX_FRAME) {
        Some(n) => {
            out[at..at + 4].copy_from_slice(&n.to_le_bytes());
            Ok(())
        }
        None => {
            out.truncate(at);
            Err(invalid(format!("a message of {n} bytes")))
        }
    }
}

/// Writes one frame in a single `write_all`, so that an unbuffered pipe gets it whole.
pub fn write_frame(out: &mut impl Write, payload: &[u8]) -> io::Result<()> {
    let mut frame = Vec::with_capacity(4 + payload.len());
    push_frame(&mut frame, |f| f.extend_from_slice(payload))?;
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

/// Runs one request on `slave`: the one place a request becomes a [`Slave`] call.
pub fn answer(slave: &mut dyn Slave, request: Request<'_>) -> Reply {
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
        Request::Reset => done(slave.reset()),
        Request::SetRealInputDerivatives {
            vrs,
            orders,
            values,
        } => done(slave.set_real_input_derivatives(&vrs, &orders, &values)),
        Request::SaveState => done(slave.save_state()),
        Request::RestoreState => done(slave.restore_state()),
        Request::GetRealOutputDerivatives { vrs, orders } => {
            let mut values = vec![0.0; vrs.len()];
            match slave.get_real_output_derivatives(&vrs, &orders, &mut values) {
                Ok(()) => Reply::Reals(values),
                Err(e) => Reply::failed(e),
            }
        }
    }
}

/// Answers requests from `input` on `output` until `input` ends. A continuation after a
/// request that failed or was skipped is skipped; each answer is written as soon as it is
/// known, so that a later call that crashes or hangs is the one the master blames.
pub fn serve(
    slave: &mut dyn Slave,
    input: &mut impl Read,
    output: &mut impl Write,
) -> io::Result<()> {
    let mut failed = false;
    let mut frame = Vec::new();
    while let Some(payload) = read_frame(input)? {
        let (continues, request) = Request::decode_flagged(&payload)?;
        let reply = if continues && failed {
            Reply::Skipped
        } else {
            answer(slave, request)
        };
        failed = matches!(reply, Reply::Failed { .. } | Reply::Skipped);
        frame.clear();
        push_frame(&mut frame, |out| reply.encode_into(out))?;
        output.write_all(&frame)?;
        output.flush()?;
    }
    Ok(())
}

fn hello(capabilities: u8, reply: &Reply) -> Vec<u8> {
    let mut payload = MAGIC.to_vec();
    payload.push(capabilities);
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

/// How long a slave host waits awake for the next request before it sleeps on its stdin:
/// the next batch usually follows within microseconds (the set and the read of an
/// exchange, then the step, then the next exchange), while a sleep costs a wake-up of tens
/// of microseconds. Past the first microsecond the host yields its core between looks, so
/// that the master and the other slaves it shares a core with run.
const HOST_SPIN: shm::Spin = shm::Spin {
    busy: Duration::from_micros(1),
    yielding: Duration::from_micros(100),
};

/// The requests, from the shared ring, and the end of input, from stdin: the master writes
/// a byte there to wake a host that sleeps, and closes it when it is done.
struct HostInput<'a> {
    rx: shm::Receiver,
    /// The master's announcement that it sleeps, and its pipe.
    master: shm::Peer,
    wake: &'a File,
    stdin: io::StdinLock<'static>,
}

/// Wakes the master if it sleeps waiting for what was written.
fn wake_master(master: &shm::Peer, mut wake: &File) -> io::Result<()> {
    if master.take_sleep() {
        wake.write_all(&[0])?;
    }
    Ok(())
}

impl Read for HostInput<'_> {
    fn read(&mut self, buffer: &mut [u8]) -> io::Result<usize> {
        loop {
            let n = self.rx.read(buffer)?;
            if n > 0 || buffer.is_empty() {
                return Ok(n);
            }
            // Nothing left to do: every answer is written, so the master that sleeps
            // waiting for one is woken now (and only now: once per batch).
            wake_master(&self.master, self.wake)?;
            if self.rx.spin(HOST_SPIN) || !self.rx.announce_sleep() {
                continue;
            }
            let mut bytes = [0u8; 64];
            let read = self.stdin.read(&mut bytes);
            self.rx.awake();
            match read {
                // The master closed the pipe: the end of input.
                Ok(0) => return Ok(0),
                Ok(_) => {}
                Err(e) if e.kind() == io::ErrorKind::Interrupted => {}
                Err(e) => return Err(e),
            }
        }
    }
}

/// The answers, into the shared ring.
struct HostOutput<'a> {
    tx: shm::Sender,
    master: shm::Peer,
    wake: &'a File,
}

impl Write for HostOutput<'_> {
    fn write(&mut self, bytes: &[u8]) -> io::Result<usize> {
        loop {
            let n = self.tx.write(bytes)?;
            if n > 0 || bytes.is_empty() {
                return Ok(n);
            }
            // The ring is full of answers: the master makes room once it is awake.
            wake_master(&self.master, self.wake)?;
            if hung_up(0) {
                return Err(io::ErrorKind::BrokenPipe.into());
            }
            std::thread::sleep(Duration::from_micros(50));
        }
    }

    fn flush(&mut self) -> io::Result<()> {
        // Every write is published at once.
        Ok(())
    }
}

/// The descriptor of the shared memory the master passed, taken out of the environment
/// so that nothing the FMU starts sees it.
fn take_shm() -> Result<Option<OwnedFd>, String> {
    let Some(value) = std::env::var_os(SHM_ENV) else {
        return Ok(None);
    };
    std::env::remove_var(SHM_ENV);
    let fd: RawFd = value
        .to_str()
        .and_then(|v| v.parse().ok())
        .filter(|&fd| fd > 2)
        .ok_or_else(|| format!("{SHM_ENV}={value:?} is not a descriptor"))?;
    // SAFETY: the master made this descriptor for this process, and nothing else here
    // knows of it.
    Ok(Some(unsafe { OwnedFd::from_raw_fd(fd) }))
}

/// The child's side: loads the FMU at `fmu` (a file or an unpacked directory),
/// instantiates it as `name`, says whether that worked, then serves requests until stdin
/// closes. Errors are for the child's stderr; the master learns of them from its exit.
///
/// Started by [`RemoteSlave::spawn`], it talks through the shared memory it was given;
/// without it (run by hand), through stdin and stdout.
pub fn host(fmu: &Path, name: &str, options: &InstanceOptions) -> Result<(), String> {
    // Before any thread starts: the environment is changed here.
    let shm = take_shm()?;
    let output = take_stdout().map_err(|e| format!("stdout: {e}"))?;
    exit_with_parent();
    match shm {
        Some(fd) => {
            let ends = shm::open(fd).map_err(|e| format!("the shared memory: {e}"))?;
            let mut input = HostInput {
                rx: ends.rx,
                master: ends.peer.clone(),
                wake: &output,
                stdin: io::stdin().lock(),
            };
            let mut answers = HostOutput {
                tx: ends.tx,
                master: ends.peer,
                wake: &output,
            };
            run_host(fmu, name, options, &mut input, &mut answers)
        }
        None => {
            let mut answers = BufWriter::new(&output);
            run_host(fmu, name, options, &mut io::stdin().lock(), &mut answers)
        }
    }
}

fn run_host(
    fmu: &Path,
    name: &str,
    options: &InstanceOptions,
    input: &mut impl Read,
    output: &mut impl Write,
) -> Result<(), String> {
    let mut send = |capabilities: u8, reply: Reply| {
        write_frame(output, &hello(capabilities, &reply))
            .map_err(|e| format!("cannot answer the master: {e}"))
    };
    // Leniently: the master validated this very FMU before it started the host, and said
    // what it accepted; the host must not refuse what the master agreed to run.
    let lenient = LoadOptions { lenient: true };
    let loaded = Fmu::load_with(fmu, lenient)
        .map_err(|e| e.to_string())
        .and_then(|fmu| {
            let instance = fmu
                .instantiate_slave(name, options)
                .map_err(|e| e.to_string())?;
            Ok((fmu, instance))
        });
    let (_fmu, mut instance) = match loaded {
        Ok(loaded) => loaded,
        Err(message) => {
            send(
                0,
                Reply::Failed {
                    status: "not instantiated".into(),
                    message: message.clone(),
                },
            )?;
            return Err(message);
        }
    };
    let mut capabilities = 0;
    if instance.can_interpolate_inputs() {
        capabilities |= CAN_INTERPOLATE_INPUTS;
    }
    if instance.can_save_state() {
        capabilities |= CAN_SAVE_STATE;
    }
    capabilities |=
        (instance.max_output_derivative_order().min(3) as u8) << OUTPUT_DERIVATIVE_ORDER_SHIFT;
    send(capabilities, Reply::Done)?;
    serve(instance.as_mut(), input, output).map_err(|e| format!("talking to the master: {e}"))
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

/// Where a read's values go.
enum Out<'a> {
    Real(&'a mut [f64]),
    Integer(&'a mut [i32]),
    Boolean(&'a mut [bool]),
}

impl Out<'_> {
    fn len(&self) -> usize {
        match self {
            Out::Real(v) => v.len(),
            Out::Integer(v) => v.len(),
            Out::Boolean(v) => v.len(),
        }
    }
}

/// Copies a reply's values into `out`, which must be as long as the reply.
fn fill(payload: &[u8], out: Out<'_>) -> io::Result<()> {
    let mut d = Decoder(payload);
    let tag = d.u8()?;
    match (tag, out) {
        (REALS, Out::Real(out)) => {
            if d.count(8)? != out.len() {
                return Err(invalid("a wrong number of values"));
            }
            for v in out.iter_mut() {
                *v = d.f64()?;
            }
        }
        (INTEGERS, Out::Integer(out)) => {
            if d.count(4)? != out.len() {
                return Err(invalid("a wrong number of values"));
            }
            for v in out.iter_mut() {
                *v = i32::from_le_bytes(d.u32()?.to_le_bytes());
            }
        }
        (BOOLEANS, Out::Boolean(out)) => {
            if d.count(1)? != out.len() {
                return Err(invalid("a wrong number of values"));
            }
            for v in out.iter_mut() {
                *v = boolean(d.u8()?)?;
            }
        }
        _ => return Err(invalid("an answer of another kind")),
    }
    d.end(())
}

#[repr(C)]
struct PollFd {
    fd: c_int,
    events: i16,
    revents: i16,
}

const POLLIN: i16 = 1;
const POLLHUP: i16 = 0x10;

extern "C" {
    // POSIX, from the C library std links anyway.
    fn poll(fds: *mut PollFd, nfds: c_ulong, timeout: c_int) -> c_int;
}

/// Whether `fd` has input (or its end) within `timeout`; `false` also when a signal cut
/// the wait short.
fn readable(fd: c_int, timeout: Duration) -> io::Result<bool> {
    let mut entry = PollFd {
        fd,
        events: POLLIN,
        revents: 0,
    };
    // Rounded up, so that a wait for less than a millisecond still waits.
    let ms = c_int::try_from(timeout.as_micros().div_ceil(1000)).unwrap_or(c_int::MAX);
    // SAFETY: one valid entry, for a descriptor this process owns.
    let n = unsafe { poll(&mut entry, 1, ms) };
    if n < 0 {
        let e = io::Error::last_os_error();
        return if e.kind() == io::ErrorKind::Interrupted {
            Ok(false)
        } else {
            Err(e)
        };
    }
    Ok(n > 0)
}

/// Whether the other end of the pipe `fd` reads from is closed.
fn hung_up(fd: c_int) -> bool {
    let mut entry = PollFd {
        fd,
        events: POLLIN,
        revents: 0,
    };
    // SAFETY: one valid entry; a timeout of 0 only looks.
    let n = unsafe { poll(&mut entry, 1, 0) };
    n > 0 && entry.revents & POLLHUP != 0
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
            started: None,
            fetched: Vec::new(),
            generation: 0,
            observing: false,
            serving: false,
            position: 0,
            timeout,
            gone: None,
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
                Ok(Reply::Failed { status, message }) => Ok((status, message)),
                Ok(other) => Err(invalid(format!("it answered {other:?}"))),
                Err(e) => Err(e),
            };
            match expect {
                Expect::Ack(_) => match tag {
                    Some(DONE | SKIPPED) if payload.len() == 1 => {}
                    _ => {
                        return match failed(payload) {
                            Ok((status, message)) => Err(self.error(call, &status, message)),
                            Err(e) => Err(self.not_understood(call, &e)),
                        }
                    }
                },
                Expect::Call(_) => {}
                Expect::Step => {
                    let outcome = match Reply::decode(payload) {
                        Ok(Reply::Done) => Ok(StepOutcome::Complete),
                        Ok(Reply::Terminated { time }) => Ok(StepOutcome::Terminated { time }),
                        Ok(Reply::Failed { status, message }) => {
                            Err(self.error(call, &status, message))
                        }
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
                    };
                    let result = match (tag, fill(payload, out)) {
                        (_, Ok(())) => Ok(()),
                        (Some(SKIPPED), _) => {
                            Err(self.error(call, "not called", "an earlier call failed".into()))
                        }
                        (_, Err(e)) => match failed(payload) {
                            Ok((status, message)) => Err(self.error(call, &status, message)),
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
        if self.observing {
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
                    (None, _) => Err(self.error(call, "nothing", "no answer was read".into())),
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
                Ok(Reply::Failed { status, message }) => Err(self.error(call, &status, message)),
                Ok(other) => {
                    let why = self.abandon(&format!("it answered {other:?}"));
                    Err(self.error(call, "a wrong answer", why))
                }
                Err(_) => Err(self.not_understood(call, &e)),
            },
        }
    }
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

    fn save_state(&mut self) -> Result<(), SlaveError> {
        self.call_done(Request::SaveState)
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

    fn restore_state(&mut self) -> Result<(), SlaveError> {
        self.call_done(Request::RestoreState)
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

    fn start_step(&mut self, time: f64, step: f64) {
        if self.gone.is_some() {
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
        let same =
            |s: &Started| s.time.to_bits() == time.to_bits() && s.step.to_bits() == step.to_bits();
        if !self.started.as_ref().is_some_and(same) {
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

#[cfg(test)]
mod tests {
    use super::*;
    use std::io::Cursor;

    fn every_request() -> Vec<Request<'static>> {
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
                vrs: vec![0, u32::MAX, 7].into(),
                // NaN with a payload, a subnormal and negative zero must cross unchanged.
                values: vec![f64::from_bits(0x7ff8_dead_beef_0001), 5e-324, -0.0].into(),
            },
            Request::GetReal { vrs: vec![].into() },
            Request::SetInteger {
                vrs: vec![3, 4].into(),
                values: vec![i32::MIN, -1].into(),
            },
            Request::GetInteger {
                vrs: vec![9].into(),
            },
            Request::SetBoolean {
                vrs: vec![1, 2].into(),
                values: vec![true, false].into(),
            },
            Request::GetBoolean {
                vrs: vec![1, 2].into(),
            },
            Request::DoStep {
                time: 0.1 + 0.2,
                step: 1e-3,
            },
            Request::Terminate,
            Request::Reset,
            Request::SetRealInputDerivatives {
                vrs: vec![2, 2, 3].into(),
                orders: vec![1, 2, 1].into(),
                values: vec![-1.5e300, f64::from_bits(0xfff8_0000_0000_0042), 0.0].into(),
            },
            Request::SaveState,
            Request::RestoreState,
            Request::GetRealOutputDerivatives {
                vrs: vec![1, 1, 4].into(),
                orders: vec![1, 2, 1].into(),
            },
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
            vrs: vec![1, 2].into(),
            values: vec![1.0, 2.0].into(),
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
        fn reset(&mut self) -> Result<(), SlaveError> {
            self.calls.push("reset".into());
            Ok(())
        }
        fn get_real_output_derivatives(
            &mut self,
            vrs: &[u32],
            orders: &[i32],
            values: &mut [f64],
        ) -> Result<(), SlaveError> {
            for ((v, &vr), &order) in values.iter_mut().zip(vrs).zip(orders) {
                *v = f64::from(vr) + 0.5 * f64::from(order);
            }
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
                vrs: vec![5].into(),
                values: vec![f64::from_bits(0x7ff0_0000_0000_0001)].into(),
            },
            Request::GetReal {
                vrs: vec![5, 6].into(),
            },
            Request::GetInteger {
                vrs: vec![1].into(),
            },
            Request::GetBoolean {
                vrs: vec![1, 2].into(),
            },
            Request::GetRealOutputDerivatives {
                vrs: vec![3, 3].into(),
                orders: vec![1, 2].into(),
            },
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
            Request::Reset,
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
        assert_eq!(replies[5], Reply::Reals(vec![3.5, 4.0]));
        assert_eq!(replies[6], Reply::Done);
        // A normal end crosses with its time; a failure with its status.
        assert_eq!(replies[7], Reply::Terminated { time: Some(0.8) });
        assert_eq!(
            replies[8],
            Reply::Failed {
                status: "fmi2Discard".into(),
                message: "too late: 1".into()
            }
        );
        assert_eq!(
            slave.calls,
            [
                "setup Some(1e-8) 0 Some(2.0)",
                "set_real [5]",
                "terminate",
                "reset"
            ]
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
