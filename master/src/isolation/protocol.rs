//! The bytes of the protocol: frames of a little-endian `u32` length and a payload, the
//! payload a tag byte and the call's arguments, every `f64` as its bit pattern. A
//! [`Request`] is one [`Slave`](crate::slave::Slave) call, a [`Reply`] its answer.

use std::borrow::Cow;
use std::io::{self, Read, Write};

use crate::slave::SlaveError;
use crate::system::Carrier;

/// The first bytes the child sends: it is a `cosim` slave host speaking this protocol
/// (and not, say, an FMU that printed to stdout before the host could protect it).
pub(super) const MAGIC: &[u8; 8] = b"cosim\0\x06\0";

// The capabilities the child's first answer carries after [`MAGIC`], as bits of one byte:
// `Slave::can_interpolate_inputs` and `Slave::can_save_state` take `&self`, so the master
// must know them without asking.
pub(super) const CAN_INTERPOLATE_INPUTS: u8 = 1;
pub(super) const CAN_SAVE_STATE: u8 = 2;
/// [`Slave::max_output_derivative_order`](crate::slave::Slave::max_output_derivative_order),
/// at most 3, in bits 2 and 3.
pub(super) const OUTPUT_DERIVATIVE_ORDER_SHIFT: u8 = 2;

/// Larger frames are garbage, not a request: refuse them rather than allocate.
pub(super) const MAX_FRAME: usize = 1 << 26;

/// The child's answer to one [`Request`].
#[derive(Clone, Debug, PartialEq)]
pub enum Reply {
    Done,
    Reals(Vec<f64>),
    Integers(Vec<i32>),
    Booleans(Vec<bool>),
    /// FMI 3.0 Int64/UInt64 values, both ranges in one `i128`.
    Integers64(Vec<i128>),
    /// String values (FMI 3.0 Binary ones as hexadecimal).
    Texts(Vec<String>),
    /// `fmi2DoStep` ended the simulation normally
    /// ([`StepOutcome::Terminated`](crate::slave::StepOutcome::Terminated)).
    Terminated {
        time: Option<f64>,
    },
    /// The call failed in the child: the [`SlaveError`]'s call, status and message. The
    /// call is the one that failed inside the request (a Model Exchange step fails in, say,
    /// `fmi2GetDerivatives`); empty when the host itself refused the request.
    Failed {
        call: String,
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
    fn i128s(&mut self, vs: &[i128]) {
        self.count(vs.len());
        for &v in vs {
            self.0.extend_from_slice(&v.to_le_bytes());
        }
    }
    fn strs(&mut self, vs: &[String]) {
        self.count(vs.len());
        for v in vs {
            self.str(v);
        }
    }
}

pub(super) fn invalid(what: impl Into<String>) -> io::Error {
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
    fn i128(&mut self) -> io::Result<i128> {
        let mut b = [0; 16];
        b.copy_from_slice(self.take(16)?);
        Ok(i128::from_le_bytes(b))
    }
    fn i128s(&mut self) -> io::Result<Vec<i128>> {
        let n = self.count(16)?;
        (0..n).map(|_| self.i128()).collect()
    }
    /// Strings, each at least its 4-byte length: the count is checked against that.
    fn strs(&mut self) -> io::Result<Vec<String>> {
        let n = self.count(4)?;
        (0..n).map(|_| self.str()).collect()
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
const SET_INTEGER64: u8 = 17;
const GET_INTEGER64: u8 = 18;
const SET_TEXT: u8 = 19;
const GET_TEXT: u8 = 20;
/// Or'ed into a request's tag: run it only if the request before it succeeded.
const CONTINUES: u8 = 0x80;

// Reply tags.
pub(super) const DONE: u8 = 0;
const FAILED: u8 = 1;
const REALS: u8 = 2;
const INTEGERS: u8 = 3;
const BOOLEANS: u8 = 4;
const TERMINATED: u8 = 5;
pub(super) const SKIPPED: u8 = 6;
const INTEGERS64: u8 = 7;
const TEXTS: u8 = 8;

/// One [`Slave`](crate::slave::Slave) call. The master encodes it over the caller's
/// arrays, borrowed, so that a step's calls allocate nothing; the child decodes it into
/// arrays of its own.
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
    SetInteger64 {
        vrs: Cow<'a, [u32]>,
        values: Cow<'a, [i128]>,
    },
    GetInteger64 {
        vrs: Cow<'a, [u32]>,
    },
    SetText {
        vrs: Cow<'a, [u32]>,
        values: Cow<'a, [String]>,
    },
    GetText {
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
            Carrier::Integer64 => Request::GetInteger64 { vrs },
            Carrier::Text => Request::GetText { vrs },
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
            Request::SetInteger64 { .. } => "fmi3SetInt64",
            Request::GetInteger64 { .. } => "fmi3GetInt64",
            Request::SetText { .. } => "fmi2SetString",
            Request::GetText { .. } => "fmi2GetString",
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
            Request::SetInteger64 { .. } => SET_INTEGER64,
            Request::GetInteger64 { .. } => GET_INTEGER64,
            Request::SetText { .. } => SET_TEXT,
            Request::GetText { .. } => GET_TEXT,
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
    pub(super) fn encode_into(&self, out: &mut Vec<u8>, continues: bool) {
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
            | Request::GetBoolean { vrs }
            | Request::GetInteger64 { vrs }
            | Request::GetText { vrs } => e.u32s(vrs),
            Request::SetInteger64 { vrs, values } => {
                e.u32s(vrs);
                e.i128s(values);
            }
            Request::SetText { vrs, values } => {
                e.u32s(vrs);
                e.strs(values);
            }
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
            SET_INTEGER64 => Request::SetInteger64 {
                vrs: d.u32s()?.into(),
                values: d.i128s()?.into(),
            },
            GET_INTEGER64 => Request::GetInteger64 {
                vrs: d.u32s()?.into(),
            },
            SET_TEXT => Request::SetText {
                vrs: d.u32s()?.into(),
                values: d.strs()?.into(),
            },
            GET_TEXT => Request::GetText {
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
    pub(super) fn failed(e: SlaveError) -> Reply {
        Reply::Failed {
            call: e.call.to_owned(),
            status: e.status,
            message: e.message,
        }
    }

    pub(super) fn encode_into(&self, out: &mut Vec<u8>) {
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
            Reply::Integers64(v) => {
                e.u8(INTEGERS64);
                e.i128s(v);
            }
            Reply::Texts(v) => {
                e.u8(TEXTS);
                e.strs(v);
            }
            Reply::Terminated { time } => {
                e.u8(TERMINATED);
                e.optional(*time);
            }
            Reply::Failed {
                call,
                status,
                message,
            } => {
                e.u8(FAILED);
                e.str(call);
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
            INTEGERS64 => Reply::Integers64(d.i128s()?),
            TEXTS => Reply::Texts(d.strs()?),
            TERMINATED => Reply::Terminated {
                time: d.optional()?,
            },
            FAILED => Reply::Failed {
                call: d.str()?,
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
pub(super) fn push_frame(out: &mut Vec<u8>, build: impl FnOnce(&mut Vec<u8>)) -> io::Result<()> {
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

pub(super) fn hello(capabilities: u8, reply: &Reply) -> Vec<u8> {
    let mut payload = MAGIC.to_vec();
    payload.push(capabilities);
    payload.extend(reply.encode());
    payload
}

/// Where a read's values go.
pub(super) enum Out<'a> {
    Real(&'a mut [f64]),
    Integer(&'a mut [i32]),
    Boolean(&'a mut [bool]),
    Integer64(&'a mut [i128]),
    Text(&'a mut [String]),
}

impl Out<'_> {
    pub(super) fn len(&self) -> usize {
        match self {
            Out::Real(v) => v.len(),
            Out::Integer(v) => v.len(),
            Out::Boolean(v) => v.len(),
            Out::Integer64(v) => v.len(),
            Out::Text(v) => v.len(),
        }
    }
}

/// Copies a reply's values into `out`, which must be as long as the reply.
pub(super) fn fill(payload: &[u8], out: Out<'_>) -> io::Result<()> {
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
        (INTEGERS64, Out::Integer64(out)) => {
            if d.count(16)? != out.len() {
                return Err(invalid("a wrong number of values"));
            }
            for v in out.iter_mut() {
                *v = d.i128()?;
            }
        }
        (TEXTS, Out::Text(out)) => {
            if d.count(4)? != out.len() {
                return Err(invalid("a wrong number of values"));
            }
            for v in out.iter_mut() {
                *v = d.str()?;
            }
        }
        _ => return Err(invalid("an answer of another kind")),
    }
    d.end(())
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
            // The extremes of Int64 and UInt64 in one i128 each.
            Request::SetInteger64 {
                vrs: vec![5, 6].into(),
                values: vec![i128::from(i64::MIN), i128::from(u64::MAX)].into(),
            },
            Request::GetInteger64 {
                vrs: vec![5].into(),
            },
            // An empty string, one with a comma and quotes, and one beyond ASCII.
            Request::SetText {
                vrs: vec![7, 8, 9].into(),
                values: vec![String::new(), "a, \"b\"".into(), "\u{e9}t\u{e9}".into()].into(),
            },
            Request::GetText {
                vrs: vec![7].into(),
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
            Reply::Integers64(vec![i128::from(i64::MIN), i128::from(u64::MAX)]),
            Reply::Texts(vec![String::new(), "666f6f".into()]),
            Reply::Terminated { time: Some(9.0) },
            Reply::Terminated { time: None },
            Reply::Failed {
                call: "fmi2GetDerivatives".into(),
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
        assert!(Reply::decode(&[TEXTS, 0xff, 0xff, 0xff, 0xff]).is_err());
        assert!(Reply::decode(&[INTEGERS64, 1, 0, 0, 0, 7]).is_err());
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
}
