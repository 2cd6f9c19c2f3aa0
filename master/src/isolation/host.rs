//! The child's side: [`host`] loads the FMU and instantiates it, [`serve`] answers the
//! master's requests, [`answer`] turns each into its [`Slave`] call.

use std::fs::File;
use std::io::{self, BufWriter, Read, Write};
use std::os::fd::{FromRawFd, OwnedFd, RawFd};
use std::path::Path;
use std::time::Duration;

use super::protocol::{
    hello, push_frame, read_frame, write_frame, Reply, Request, CAN_INTERPOLATE_INPUTS,
    CAN_SAVE_STATE, OUTPUT_DERIVATIVE_ORDER_SHIFT,
};
use super::sys::{exit_with_parent, hung_up, take_stdout};
use super::{shm, SHM_ENV};
use crate::importer::{Fmu, InstanceOptions, Integration, Interface, LoadOptions};
use crate::slave::{Slave, SlaveError, StepOutcome};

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
        Request::SetInteger64 { vrs, values } => done(slave.set_integer64(&vrs, &values)),
        Request::GetInteger64 { vrs } => {
            let mut values = vec![0; vrs.len()];
            match slave.get_integer64(&vrs, &mut values) {
                Ok(()) => Reply::Integers64(values),
                Err(e) => Reply::failed(e),
            }
        }
        Request::SetText { vrs, values } => done(slave.set_text(&vrs, &values)),
        Request::GetText { vrs } => {
            let mut values = vec![String::new(); vrs.len()];
            match slave.get_text(&vrs, &mut values) {
                Ok(()) => Reply::Texts(values),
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
/// Started by [`RemoteSlave::spawn`](super::RemoteSlave::spawn), it talks through the shared memory it was given;
/// without it (run by hand), through stdin and stdout.
pub fn host(fmu: &Path, name: &str, options: &InstanceOptions) -> Result<(), String> {
    host_with(fmu, name, options, None)
}

/// [`host`], running the FMU as Model Exchange, integrated as `model_exchange` says, when
/// that is given.
pub fn host_with(
    fmu: &Path,
    name: &str,
    options: &InstanceOptions,
    model_exchange: Option<Integration>,
) -> Result<(), String> {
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
            run_host(fmu, name, options, model_exchange, &mut input, &mut answers)
        }
        None => {
            let mut answers = BufWriter::new(&output);
            run_host(
                fmu,
                name,
                options,
                model_exchange,
                &mut io::stdin().lock(),
                &mut answers,
            )
        }
    }
}

fn run_host(
    fmu: &Path,
    name: &str,
    options: &InstanceOptions,
    model_exchange: Option<Integration>,
    input: &mut impl Read,
    output: &mut impl Write,
) -> Result<(), String> {
    let mut send = |capabilities: u8, reply: Reply| {
        write_frame(output, &hello(capabilities, &reply))
            .map_err(|e| format!("cannot answer the master: {e}"))
    };
    // Leniently: the master validated this very FMU before it started the host, and said
    // what it accepted; the host must not refuse what the master agreed to run.
    let lenient = LoadOptions {
        lenient: true,
        interface: Some(if model_exchange.is_some() {
            Interface::ModelExchange
        } else {
            Interface::CoSimulation
        }),
    };
    let loaded = Fmu::load_with(fmu, lenient)
        .map_err(|e| e.to_string())
        .and_then(|mut fmu| {
            if let Some(integration) = model_exchange {
                fmu.set_integration(integration);
            }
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
                    call: String::new(),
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

#[cfg(test)]
mod tests {
    use super::*;
    use std::io::Cursor;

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
                call: "fmi2DoStep".into(),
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
}
