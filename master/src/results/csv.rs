//! Rows as CSV text, formatted and written on a thread of their own while the run goes
//! on, into an [`Output`] (see [`super::destination`] for where the text ends up). Numbers
//! are written in their shortest round-trip form ([`crate::float_text`]), so a reader gets
//! back the exact `f64` the master exchanged.

use std::io;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{sync_channel, Receiver, SyncSender};
use std::sync::{Arc, Condvar, Mutex, MutexGuard};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use super::destination::{io_error, refuse, Kept, Kind, Output, Sink};
use super::{Columns, ResultsError};
use crate::algorithm::{Observer, Values};
use crate::float_text;
use crate::human::Human;
use crate::interrupt;
use crate::system::Carrier;

/// The text of a chunk of rows is about this size.
const CHUNK: usize = 64 * 1024;

/// Values per chunk of rows handed to the writer thread (a chunk ends at a row's end): about
/// 64 KiB of text at the usual 10 to 25 bytes a value.
const CHUNK_VALUES: usize = 4096;

/// Chunks in circulation between the run and the writer thread: one filled by the run, the
/// others written or waiting to be; the run waits only when the writer is that far behind.
const CHUNKS: usize = 3;

/// How the values of one row lie in a [`Rows`] chunk, and how to write them as text.
struct Layout {
    columns: Columns,
    /// Per row: the time and the Real columns, the Integer columns, the Boolean columns.
    reals: usize,
    integers: usize,
    booleans: usize,
    wide: usize,
    /// Rows per chunk.
    rows: usize,
}

impl Layout {
    fn new(columns: Columns) -> Layout {
        let count = |c: Carrier| columns.slots.iter().filter(|s| s.carrier == c).count();
        let (reals, integers, booleans, wide) = (
            1 + count(Carrier::Real),
            count(Carrier::Integer),
            count(Carrier::Boolean),
            count(Carrier::Integer64),
        );
        let cells = reals + integers + booleans + wide + count(Carrier::Text);
        let rows = (CHUNK_VALUES / cells).max(1);
        Layout {
            columns,
            reals,
            integers,
            booleans,
            wide,
            rows,
        }
    }

    /// An empty chunk that holds [`Layout::rows`] rows without growing.
    fn chunk(&self) -> Rows {
        Rows {
            reals: Vec::with_capacity(self.rows * self.reals),
            integers: Vec::with_capacity(self.rows * self.integers),
            booleans: Vec::with_capacity(self.rows * self.booleans),
            wide: Vec::with_capacity(self.rows * self.wide),
            text: String::new(),
            text_ends: Vec::new(),
            rows: 0,
        }
    }

    /// Appends the rows of `chunk` as CSV lines.
    fn format(&self, chunk: &Rows, out: &mut Vec<u8>) {
        let (mut reals, mut integers, mut booleans, mut wide) = (
            chunk.reals.iter(),
            chunk.integers.iter(),
            chunk.booleans.iter(),
            chunk.wide.iter(),
        );
        let (mut text_ends, mut text_start) = (chunk.text_ends.iter(), 0);
        for _ in 0..chunk.rows {
            // float_text writes `{:?}`'s text, the shortest that reads back as the same f64.
            if let Some(&time) = reals.next() {
                float_text::push(out, time);
            }
            for slot in &self.columns.slots {
                out.push(b',');
                match slot.carrier {
                    Carrier::Real => {
                        if let Some(&x) = reals.next() {
                            float_text::push(out, x);
                        }
                    }
                    Carrier::Integer => {
                        if let Some(&n) = integers.next() {
                            push_integer(out, n);
                        }
                    }
                    Carrier::Integer64 => {
                        if let Some(&n) = wide.next() {
                            push_wide(out, n);
                        }
                    }
                    Carrier::Boolean => {
                        if let Some(&b) = booleans.next() {
                            out.push(if b { b'1' } else { b'0' });
                        }
                    }
                    Carrier::Text => {
                        if let Some(&end) = text_ends.next() {
                            push_text(out, chunk.text.get(text_start..end).unwrap_or(""));
                            text_start = end;
                        }
                    }
                }
            }
            out.push(b'\n');
        }
    }
}

/// Appends a text cell, quoted as CSV requires it (and only then, as the Reference FMUs'
/// results are written).
fn push_text(out: &mut Vec<u8>, text: &str) {
    if needs_quotes(text) {
        out.push(b'"');
        for &b in text.as_bytes() {
            if b == b'"' {
                out.push(b'"');
            }
            out.push(b);
        }
        out.push(b'"');
    } else {
        out.extend_from_slice(text.as_bytes());
    }
}

/// Whether a cell must be quoted to read back as itself.
pub(crate) fn needs_quotes(text: &str) -> bool {
    text.contains([',', '"', '\n', '\r']) || text.starts_with(' ') || text.ends_with(' ')
}

/// Appends `n` as `{}` writes it.
fn push_integer(out: &mut Vec<u8>, n: i32) {
    let mut digits = [0u8; 10];
    let mut at = digits.len();
    let mut m = n.unsigned_abs();
    loop {
        at -= 1;
        digits[at] = b'0' + (m % 10) as u8;
        m /= 10;
        if m == 0 {
            break;
        }
    }
    if n < 0 {
        out.push(b'-');
    }
    out.extend_from_slice(&digits[at..]);
}

/// Appends `n` as `{}` writes it; apart from [`push_integer`] so the 32-bit columns keep
/// their cheaper division.
fn push_wide(out: &mut Vec<u8>, n: i128) {
    let mut digits = [0u8; 40];
    let mut at = digits.len();
    let mut m = n.unsigned_abs();
    loop {
        at -= 1;
        digits[at] = b'0' + (m % 10) as u8;
        m /= 10;
        if m == 0 {
            break;
        }
    }
    if n < 0 {
        out.push(b'-');
    }
    out.extend_from_slice(&digits[at..]);
}

/// Rows as the run recorded them, not yet text: per row the values [`Layout`] says.
struct Rows {
    reals: Vec<f64>,
    integers: Vec<i32>,
    booleans: Vec<bool>,
    wide: Vec<i128>,
    /// The text cells one after another, each ending where `text_ends` says: two buffers
    /// that a reused chunk keeps, rather than a string per cell.
    text: String,
    text_ends: Vec<usize>,
    rows: usize,
}

impl Rows {
    fn clear(&mut self) {
        self.reals.clear();
        self.integers.clear();
        self.booleans.clear();
        self.wide.clear();
        self.text.clear();
        self.text_ends.clear();
        self.rows = 0;
    }
}

/// The run's side: the chunk it fills and how far it got. Locked by the run for each row
/// and by the rescue, so the rescue sees whole rows only.
struct Front {
    chunk: Rows,
    rows: u64,
    last_time: Option<f64>,
    /// Chunks handed to the writer thread.
    sent: u64,
}

/// The writer thread's side: the output and what became of the chunks sent to it.
struct Back {
    output: Output,
    /// Chunks written out (or, after an error, dropped).
    written: u64,
    /// The first write error, until it is reported.
    error: Option<io::Error>,
    /// A write failed (reported or not): nothing more is written.
    failed: bool,
    /// An earlier result the run leaves as it was, for the messages.
    earlier: Option<String>,
}

impl Back {
    /// Writes `text` unless a write failed before; keeps the first error.
    fn write(&mut self, text: &[u8]) {
        if self.failed {
            return;
        }
        if let Err(e) = self.output.write_all(text) {
            self.failed = true;
            self.error = Some(e);
        }
    }
}

/// What the run, the writer thread and the rescue after a signal (see [`interrupt`]) share.
struct Shared {
    layout: Layout,
    front: Mutex<Front>,
    back: Mutex<Back>,
    /// Signalled each time the writer thread is done with a chunk.
    progress: Condvar,
    /// A write failed: the run's next row reports it.
    failed: AtomicBool,
}

/// Locks `m`: a panic elsewhere does not make the rows unreadable.
fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    m.lock().unwrap_or_else(std::sync::PoisonError::into_inner)
}

fn writer_stopped() -> io::Error {
    io::Error::other("the thread writing the results stopped")
}

/// The writer thread: formats each chunk and writes it out, then hands the chunk back.
fn write_chunks(shared: &Shared, full: Receiver<Rows>, empty: SyncSender<Rows>) {
    let mut text = Vec::with_capacity(2 * CHUNK);
    for mut chunk in full {
        text.clear();
        shared.layout.format(&chunk, &mut text);
        let mut back = lock(&shared.back);
        back.write(&text);
        if back.failed {
            shared.failed.store(true, Ordering::Release);
        }
        back.written += 1;
        drop(back);
        shared.progress.notify_all();
        chunk.clear();
        // The run has stopped taking chunks back only when it is finishing.
        if empty.send(chunk).is_err() {
            break;
        }
    }
}

/// Writes rows as the run produces them: the run stores the values, a second thread turns
/// them into text and writes it, in chunks that end at a row's end.
pub struct CsvWriter {
    shared: Arc<Shared>,
    /// Chunks to the writer thread; `None` once closed.
    full: Option<SyncSender<Rows>>,
    /// Chunks back from it.
    empty: Receiver<Rows>,
    thread: Option<JoinHandle<()>>,
    rescue: Option<Arc<dyn interrupt::Rescue>>,
}

impl CsvWriter {
    /// Opens `destination` (see [`Output::open`]) and writes the header.
    pub fn create(destination: &Path, columns: Columns) -> Result<CsvWriter, ResultsError> {
        CsvWriter::new(Output::open(destination)?, columns)
    }

    /// Writes the header to `output`. With the signal handler installed, the writer is
    /// what the rescue saves if the run cannot be stopped between two rows.
    pub fn new(output: Output, columns: Columns) -> Result<CsvWriter, ResultsError> {
        let earlier = (output.kind == Kind::Earlier)
            .then(|| format!("{} is from an earlier run", output.shown.display()));
        let shown = output.shown.clone();
        let mut header = columns.header().into_bytes();
        header.push(b'\n');
        let layout = Layout::new(columns);
        let mut back = Back {
            output,
            written: 0,
            error: None,
            failed: false,
            earlier,
        };
        back.write(&header);
        let shared = Arc::new(Shared {
            front: Mutex::new(Front {
                chunk: layout.chunk(),
                rows: 0,
                last_time: None,
                sent: 0,
            }),
            failed: AtomicBool::new(back.failed),
            back: Mutex::new(back),
            progress: Condvar::new(),
            layout,
        });
        let (full, to_write) = sync_channel(CHUNKS);
        let (written, empty) = sync_channel(CHUNKS);
        for _ in 1..CHUNKS {
            // The channel holds CHUNKS: these sends do not wait.
            written
                .send(shared.layout.chunk())
                .map_err(|_| io_error(&shown, writer_stopped()))?;
        }
        let thread = {
            let shared = Arc::clone(&shared);
            std::thread::Builder::new()
                .name("results-writer".into())
                .spawn(move || write_chunks(&shared, to_write, written))
                .map_err(|e| io_error(&shown, e))?
        };
        let rescue = interrupt::installed().then(|| {
            let r: Arc<dyn interrupt::Rescue> = Arc::new(RescueRows(Arc::clone(&shared)));
            interrupt::set_rescue(Some(Arc::clone(&r)));
            r
        });
        Ok(CsvWriter {
            shared,
            full: Some(full),
            empty,
            thread: Some(thread),
            rescue,
        })
    }

    /// Rows recorded so far.
    pub fn rows(&self) -> u64 {
        lock(&self.shared.front).rows
    }

    /// Hands the rows not yet sent to the writer thread and waits for it to write them.
    /// The first write error not yet reported is returned; a writer that failed before
    /// (its error already reported) leaves `Ok(false)`.
    fn drain(&mut self) -> io::Result<bool> {
        let mut stopped = false;
        {
            let mut front = lock(&self.shared.front);
            if front.chunk.rows > 0 {
                let chunk = std::mem::replace(&mut front.chunk, Rows::empty());
                front.sent += 1;
                stopped = self.full.as_ref().is_none_or(|f| f.send(chunk).is_err());
            }
        }
        // Closing the channel ends the writer thread once it has written what it holds.
        self.full = None;
        if let Some(thread) = self.thread.take() {
            stopped |= thread.join().is_err();
        }
        let mut back = lock(&self.shared.back);
        if let Some(e) = back.error.take() {
            return Err(e);
        }
        if stopped {
            back.failed = true;
            return Err(writer_stopped());
        }
        Ok(!back.failed)
    }

    /// Writes what is left and renames the file into place; returns the path as given.
    /// Incomplete results of earlier runs stay: they are not this run's to remove.
    pub fn finish(mut self) -> Result<PathBuf, ResultsError> {
        self.forget_rescue();
        let shown = lock(&self.shared.back).output.shown.clone();
        let whole = self.drain().map_err(|e| io_error(&shown, e))?;
        if !whole {
            return Err(refuse(
                &shown,
                "a write to it failed before: the result is not complete".into(),
            ));
        }
        lock(&self.shared.back).output.commit_in_place()?;
        Ok(shown)
    }

    /// Writes what is left and keeps it as an incomplete result with `reason` (see the
    /// module documentation); an earlier result under the destination's name stays.
    pub fn finish_incomplete(mut self, reason: &str) -> Result<Kept, ResultsError> {
        self.forget_rescue();
        let shown = lock(&self.shared.back).output.shown.clone();
        self.drain().map_err(|e| io_error(&shown, e))?;
        lock(&self.shared.back).output.keep_incomplete(reason)
    }

    fn forget_rescue(&mut self) {
        if let Some(r) = self.rescue.take() {
            interrupt::clear_rescue(&r);
        }
    }
}

impl Drop for CsvWriter {
    /// A writer dropped unfinished (the run recorded nothing) removes its temporary file,
    /// which is the only file it made, once its thread has let go of it.
    fn drop(&mut self) {
        self.forget_rescue();
        self.full = None;
        if let Some(thread) = self.thread.take() {
            let _ = thread.join();
        }
    }
}

impl Observer for CsvWriter {
    fn record(&mut self, time: f64, values: &Values) -> io::Result<()> {
        if self.shared.failed.load(Ordering::Acquire) {
            // Reported once; a caller that goes on anyway is refused.
            return Err(lock(&self.shared.back)
                .error
                .take()
                .unwrap_or_else(|| io::Error::other("a write to the results file failed before")));
        }
        let shared = &*self.shared;
        let mut front = lock(&shared.front);
        let chunk = &mut front.chunk;
        chunk.reals.push(time);
        for slot in &shared.layout.columns.slots {
            match slot.carrier {
                Carrier::Real => chunk.reals.push(values.real[slot.index]),
                Carrier::Integer => chunk.integers.push(values.integer[slot.index]),
                Carrier::Boolean => chunk.booleans.push(values.boolean[slot.index]),
                Carrier::Integer64 => chunk.wide.push(values.integer64[slot.index]),
                Carrier::Text => {
                    chunk.text.push_str(&values.text[slot.index]);
                    chunk.text_ends.push(chunk.text.len());
                }
            }
        }
        chunk.rows += 1;
        let full = chunk.rows >= shared.layout.rows;
        front.rows += 1;
        front.last_time = Some(time);
        if full {
            // Under the lock, so the rescue sees each row either here or sent.
            let fresh = self.empty.recv().map_err(|_| writer_stopped())?;
            let chunk = std::mem::replace(&mut front.chunk, fresh);
            front.sent += 1;
            self.full
                .as_ref()
                .ok_or_else(writer_stopped)?
                .send(chunk)
                .map_err(|_| writer_stopped())?;
        }
        Ok(())
    }
}

impl Rows {
    /// A chunk with no room, for the moment between two.
    fn empty() -> Rows {
        Rows {
            reals: Vec::new(),
            integers: Vec::new(),
            booleans: Vec::new(),
            wide: Vec::new(),
            text: String::new(),
            text_ends: Vec::new(),
            rows: 0,
        }
    }
}

/// The rescue of a run that a signal could not stop between two rows (an FMU that does
/// not return from its call): the rows recorded so far are kept as an incomplete result,
/// exactly as if the run had stopped there.
struct RescueRows(Arc<Shared>);

impl interrupt::Rescue for RescueRows {
    fn rescue(&self, why: &str) -> String {
        let shared = &*self.0;
        // The run's thread holds its lock only while it records a row; it is elsewhere.
        let deadline = Instant::now() + Duration::from_secs(2);
        let mut front = loop {
            match shared.front.try_lock() {
                Ok(p) => break p,
                Err(std::sync::TryLockError::Poisoned(e)) => break e.into_inner(),
                Err(std::sync::TryLockError::WouldBlock) if Instant::now() < deadline => {
                    std::thread::sleep(Duration::from_millis(5))
                }
                Err(std::sync::TryLockError::WouldBlock) => {
                    return format!("{why}; the rows so far could not be saved");
                }
            }
        };
        // The front stays locked: no row is recorded after the ones saved here.
        let at = match front.last_time {
            Some(t) => format!("after t = {}: ", Human(t)),
            None => String::new(),
        };
        let reason = format!("{at}{why}");
        // The chunks sent before are written by the writer thread; wait for it.
        let sent = front.sent;
        let mut back = lock(&shared.back);
        while back.written < sent {
            let left = deadline.saturating_duration_since(Instant::now());
            if left.is_zero() {
                return format!("{reason}; the rows so far could not be saved");
            }
            back = shared
                .progress
                .wait_timeout(back, left)
                .map(|(g, _)| g)
                .unwrap_or_else(|e| e.into_inner().0);
        }
        let earlier = back
            .earlier
            .clone()
            .map_or(String::new(), |e| format!("; {e}"));
        if front.rows == 0 {
            // Nothing to keep: the temporary file goes (it is this run's own).
            if let Sink::File { temp, .. } = &mut back.output.sink {
                drop(temp.take());
            }
            return format!("{reason} (no rows were recorded){earlier}");
        }
        let rows = front.rows;
        let mut text = Vec::new();
        shared.layout.format(&front.chunk, &mut text);
        front.chunk.clear();
        back.write(&text);
        let kept = match back.error.take() {
            Some(e) => Err(e.to_string()),
            None if back.failed => Err("a write to it failed before".to_string()),
            None => back
                .output
                .keep_incomplete(&reason)
                .map_err(|e| e.to_string()),
        };
        match kept {
            Ok(kept) => format!(
                "{reason} (the run is incomplete: {}){earlier}",
                kept.describe(rows)
            ),
            Err(e) => format!("{reason} (the rows so far could not be kept: {e}){earlier}"),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::algorithm::Slot;
    use crate::results::incomplete_paths;
    use interrupt::Rescue;
    use std::fs::File;
    use std::io::BufRead;

    /// Text cells read back as themselves: quoted (quotes doubled) only where a comma, a
    /// quote, a line break or an edge space would change the row.
    #[test]
    fn text_cells_are_quoted_only_where_csv_needs_it() {
        let cell = |text: &str| {
            let mut out = Vec::new();
            push_text(&mut out, text);
            String::from_utf8(out).unwrap()
        };
        assert_eq!(cell("Set me!"), "Set me!");
        assert_eq!(cell(""), "");
        assert_eq!(cell("a,b"), "\"a,b\"");
        assert_eq!(cell("say \"hi\""), "\"say \"\"hi\"\"\"");
        assert_eq!(cell("two\nlines"), "\"two\nlines\"");
        assert_eq!(cell(" padded"), "\" padded\"");
    }

    /// Every carrier, a Real after the others so the order of the columns matters.
    fn columns() -> Columns {
        let slot = |carrier, index| Slot { carrier, index };
        Columns {
            names: vec!["a.x".into(), "a.n".into(), "a.b".into(), "a.y".into()],
            slots: vec![
                slot(Carrier::Real, 1),
                slot(Carrier::Integer, 0),
                slot(Carrier::Boolean, 0),
                slot(Carrier::Real, 0),
            ],
        }
    }

    fn values(k: u64) -> Values {
        Values {
            real: vec![k as f64 / 3.0, -(k as f64) * 1e-5],
            integer: vec![k as i32 - 7],
            boolean: vec![k.is_multiple_of(3)],
            integer64: Vec::new(),
            text: Vec::new(),
        }
    }

    fn time(k: u64) -> f64 {
        k as f64 * 0.1
    }

    /// The file `rows` rows make, written with `{:?}` and `{}` as the CSV's contract says.
    fn expected(rows: u64) -> String {
        let mut text = String::from("time,a.x,a.n,a.b,a.y\n");
        for k in 0..rows {
            let v = values(k);
            text += &format!(
                "{:?},{:?},{},{},{:?}\n",
                time(k),
                v.real[1],
                v.integer[0],
                u8::from(v.boolean[0]),
                v.real[0]
            );
        }
        text
    }

    #[test]
    fn a_finished_result_holds_every_row_as_recorded() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("r.csv");
        let mut w = CsvWriter::create(&path, columns()).unwrap();
        let rows = 5 * w.shared.layout.rows as u64 + 3;
        for k in 0..rows {
            w.record(time(k), &values(k)).unwrap();
        }
        assert_eq!(w.rows(), rows);
        w.finish().unwrap();
        assert_eq!(std::fs::read_to_string(&path).unwrap(), expected(rows));
    }

    /// The rescue after a signal keeps every row recorded, in order and whole, also those
    /// sent to the writer thread and not yet written when it starts.
    #[test]
    fn a_rescue_keeps_every_row_recorded_also_those_not_yet_written() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("r.csv");
        let mut w = CsvWriter::create(&path, columns()).unwrap();
        let shared = Arc::clone(&w.shared);
        // The writer thread stalls on its first chunk while the run sends a second and
        // records part of a third.
        let stall = lock(&shared.back);
        let rows = 2 * shared.layout.rows as u64 + 5;
        for k in 0..rows {
            w.record(time(k), &values(k)).unwrap();
        }
        assert_eq!(lock(&shared.front).sent, 2);
        let rescue = RescueRows(Arc::clone(&shared));
        let rescuer = std::thread::spawn(move || rescue.rescue("interrupted by SIGINT"));
        std::thread::sleep(Duration::from_millis(50));
        drop(stall);
        let message = rescuer.join().unwrap();
        // Whatever the writer thread might still write lands before this read.
        drop(w);
        let (csv, note) = incomplete_paths(&path);
        assert!(
            message.starts_with(&format!(
                "after t = {}: interrupted by SIGINT (the run is incomplete: {rows} rows kept in ",
                Human(time(rows - 1))
            )),
            "{message}"
        );
        assert_eq!(std::fs::read_to_string(&csv).unwrap(), expected(rows));
        assert!(std::fs::read_to_string(note)
            .unwrap()
            .contains("interrupted by SIGINT"));
        assert!(!path.exists());
    }

    /// An output to a pipe, shown as `shown`, and the pipe's reading end.
    fn pipe(shown: &str) -> (io::PipeReader, Output) {
        let (reader, writer) = io::pipe().unwrap();
        let output = Output {
            shown: shown.into(),
            kind: Kind::Stream,
            sink: Sink::Stream(File::from(std::os::fd::OwnedFd::from(writer))),
        };
        (reader, output)
    }

    #[test]
    fn a_write_error_is_reported_by_a_later_row_or_by_finish_with_its_own_text() {
        let broken_pipe = io::Error::from_raw_os_error(32).to_string();
        // A row that cannot be written is reported by the run's next rows: the writer
        // thread is never more than the chunks in circulation behind.
        let (reader, output) = pipe("p");
        let mut w = CsvWriter::new(output, columns()).unwrap();
        let mut header = String::new();
        std::io::BufReader::new(reader)
            .read_line(&mut header)
            .unwrap();
        assert_eq!(header, "time,a.x,a.n,a.b,a.y\n");
        let bound = (CHUNKS as u64 + 1) * w.shared.layout.rows as u64 + 1;
        let failed = (0..bound).find_map(|k| w.record(time(k), &values(k)).err());
        let e = failed.unwrap_or_else(|| panic!("no error within {bound} rows"));
        assert_eq!(e.kind(), io::ErrorKind::BrokenPipe);
        assert_eq!(e.to_string(), broken_pipe);
        // Reported once; going on anyway is refused too.
        assert!(w.record(0.0, &values(0)).is_err());
        drop(w);

        // An error on the last rows is finish's.
        let (reader, output) = pipe("q");
        let mut w = CsvWriter::new(output, columns()).unwrap();
        let mut header = String::new();
        std::io::BufReader::new(reader)
            .read_line(&mut header)
            .unwrap();
        for k in 0..3 {
            w.record(time(k), &values(k)).unwrap();
        }
        let e = w.finish().unwrap_err();
        assert_eq!(e.to_string(), format!("q: {broken_pipe}"));

        // A full disk, from the header on.
        let full = Path::new("/dev/full");
        let mut w = CsvWriter::create(full, columns()).unwrap();
        let e = w.record(0.0, &values(0)).unwrap_err();
        assert_eq!(e.to_string(), io::Error::from_raw_os_error(28).to_string());
    }
}
