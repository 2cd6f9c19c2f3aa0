//! FMI 3.0 structural parameters set by `--param`: the master lays the FMU out again with
//! the array sizes they give (its columns follow), and sets them in Configuration Mode,
//! between instantiation and initialization, the one state in which the standard lets them
//! change. The FMU here is a minimal C one, built by the test, that is strict where the
//! standard is: it takes its size only in Configuration Mode, and reads and writes its array
//! only with exactly as many values as that size. Nothing here needs the third-party corpus.

use std::fs;
use std::path::{Path, PathBuf};
use std::process::Command;

use fmu_tests::systems::{cosim, entries, Outcome};

/// `n` (structural, UInt64, 1 to 4, start 2) sizes the output `y`, with y[i] = i * (t + 1)
/// (1-based i); `k` (UInt64, a plain parameter) scales nothing and is there to be set
/// outside Configuration Mode.
const SIZED_C: &str = r#"
#include <stddef.h>
#include <stdint.h>
typedef int S;
typedef unsigned char B;
enum { INSTANTIATED, CONFIGURATION, INITIALIZATION, STEPPING };
static struct { int mode; uint64_t n; uint64_t k; double t; } m;
static void *me = &m;
#define OK 0
#define ERROR 3
const char *fmi3GetVersion(void) { return "3.0"; }
void *fmi3InstantiateCoSimulation(const char *a, const char *b, const char *c, B d, B e, B f,
    B g, const unsigned *h, size_t i, void *j, void *k, void *l) {
    m.mode = INSTANTIATED; m.n = 2; m.k = 1; m.t = 0; return me; }
void fmi3FreeInstance(void *x) {}
S fmi3EnterConfigurationMode(void *x) {
    if (m.mode != INSTANTIATED) return ERROR; m.mode = CONFIGURATION; return OK; }
S fmi3ExitConfigurationMode(void *x) {
    if (m.mode != CONFIGURATION) return ERROR; m.mode = INSTANTIATED; return OK; }
S fmi3EnterInitializationMode(void *x, B a, double b, double c, B d, double e) {
    if (m.mode != INSTANTIATED) return ERROR; m.mode = INITIALIZATION; m.t = c; return OK; }
S fmi3ExitInitializationMode(void *x) { m.mode = STEPPING; return OK; }
S fmi3Terminate(void *x) { return OK; }
S fmi3DoStep(void *x, double t, double h, B n, B *event, B *end, B *early, double *last) {
    m.t = t + h; *event = 0; *end = 0; *early = 0; *last = m.t; return OK; }
S fmi3GetFloat64(void *x, const unsigned *v, size_t nv, double *o, size_t no) {
    size_t at = 0;
    for (size_t i = 0; i < nv; i++) {
        if (v[i] == 0) { if (at + 1 > no) return ERROR; o[at++] = m.t; }
        else if (v[i] == 2) {
            if (at + m.n > no) return ERROR;
            for (uint64_t j = 0; j < m.n; j++) o[at++] = (double)(j + 1) * (m.t + 1);
        } else return ERROR;
    }
    return at == no ? OK : ERROR;
}
S fmi3GetUInt64(void *x, const unsigned *v, size_t nv, uint64_t *o, size_t no) {
    if (nv != no) return ERROR;
    for (size_t i = 0; i < nv; i++) {
        if (v[i] == 1) o[i] = m.n; else if (v[i] == 3) o[i] = m.k; else return ERROR; }
    return OK;
}
S fmi3SetUInt64(void *x, const unsigned *v, size_t nv, const uint64_t *o, size_t no) {
    if (nv != no) return ERROR;
    for (size_t i = 0; i < nv; i++) {
        if (v[i] == 1) {
            if (m.mode != CONFIGURATION || o[i] < 1 || o[i] > 4) return ERROR;
            m.n = o[i];
        } else if (v[i] == 3) { if (m.mode == CONFIGURATION) return ERROR; m.k = o[i]; }
        else return ERROR;
    }
    return OK;
}
#define GS(T, N) \
  S fmi3Get##N(void *x, const unsigned *v, size_t n, T *o, size_t k) { return ERROR; } \
  S fmi3Set##N(void *x, const unsigned *v, size_t n, const T *o, size_t k) { return ERROR; }
GS(float, Float32) GS(signed char, Int8) GS(unsigned char, UInt8) GS(short, Int16)
GS(unsigned short, UInt16) GS(int, Int32) GS(unsigned, UInt32) GS(long long, Int64)
GS(B, Boolean)
S fmi3SetFloat64(void *x, const unsigned *v, size_t n, const double *o, size_t k) {
    return ERROR; }
"#;

const SIZED_XML: &str = r#"<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="3.0" modelName="Sized" instantiationToken="{0}">
  <CoSimulation modelIdentifier="Sized"/>
  <ModelVariables>
    <Float64 name="time" valueReference="0" causality="independent" variability="continuous"/>
    <UInt64 name="n" valueReference="1" causality="structuralParameter" variability="tunable" start="2" min="1" max="4"/>
    <Float64 name="y" valueReference="2" causality="output">
      <Dimension valueReference="1"/>
    </Float64>
    <UInt64 name="k" valueReference="3" causality="parameter" variability="fixed" start="1"/>
  </ModelVariables>
  <ModelStructure>
    <Output valueReference="2"/>
  </ModelStructure>
</fmiModelDescription>
"#;

/// The FMU, unpacked in its own folder under `dir`.
fn sized(dir: &Path) -> PathBuf {
    let unpacked = dir.join("Sized");
    let binaries = unpacked.join("binaries/x86_64-linux");
    fs::create_dir_all(&binaries).unwrap();
    fs::write(unpacked.join("modelDescription.xml"), SIZED_XML).unwrap();
    let source = dir.join("sized.c");
    fs::write(&source, SIZED_C).unwrap();
    let cc = std::env::var("CC").unwrap_or_else(|_| "cc".into());
    let built = Command::new(&cc)
        .args(["-shared", "-fPIC", "-o"])
        .arg(binaries.join("Sized.so"))
        .arg(&source)
        .status()
        .unwrap_or_else(|e| panic!("cannot run {cc}: {e}"));
    assert!(built.success(), "{cc} failed");
    unpacked
}

fn run(fmu: &Path, out: &Path, extra: &[&str]) -> Outcome {
    let mut args = vec![
        "run".to_string(),
        fmu.display().to_string(),
        "--stop".into(),
        "1".into(),
        "--step".into(),
        "0.5".into(),
        "--out".into(),
        out.display().to_string(),
    ];
    args.extend(extra.iter().map(|s| s.to_string()));
    cosim(&args)
}

#[test]
fn a_structural_parameter_sizes_the_columns_and_reaches_the_fmu_in_configuration_mode() {
    let dir = tempfile::tempdir().unwrap();
    let fmu = sized(dir.path());
    let out = dir.path().join("r.csv");
    let declared = run(&fmu, &out, &[]);
    assert_eq!(declared.code, Some(0), "{}", declared.stderr);
    assert_eq!(
        fs::read_to_string(&out).unwrap(),
        "time,y[1],y[2]\n0.0,1.0,2.0\n0.5,1.5,3.0\n1.0,2.0,4.0\n"
    );
    // The FMU answers only with exactly n values: three columns mean it took n = 3.
    for name in ["n", "Sized.n"] {
        let given = run(
            &fmu,
            &out,
            &["--param", &format!("{name}=3"), "--param", "k=7"],
        );
        assert_eq!(given.code, Some(0), "{}", given.stderr);
        assert_eq!(
            fs::read_to_string(&out).unwrap(),
            "time,y[1],y[2],y[3]\n0.0,1.0,2.0,3.0\n0.5,1.5,3.0,4.5\n1.0,2.0,4.0,6.0\n",
            "{name}"
        );
    }
}

#[test]
fn a_value_the_fmu_or_the_type_refuses_is_one_line_and_no_file() {
    let dir = tempfile::tempdir().unwrap();
    let fmu = sized(dir.path());
    let out = dir.path().join("r.csv");
    for (value, extra, named) in [
        ("9", None, "fmi3SetUInt64"),
        ("-1", None, "`-1` is not a value of `n`"),
        ("3", Some("--isolate"), "structural parameters (n)"),
    ] {
        let before = entries(dir.path());
        let mut args = vec!["--param".to_string(), format!("n={value}")];
        args.extend(extra.map(str::to_string));
        let args: Vec<&str> = args.iter().map(String::as_str).collect();
        let outcome = run(&fmu, &out, &args);
        assert_eq!(outcome.code, Some(1), "{value}: {}", outcome.stderr);
        let errors = outcome.error_lines();
        assert_eq!(errors.len(), 1, "{}", outcome.stderr);
        assert!(errors[0].contains(named), "{named} not in {}", errors[0]);
        assert_eq!(
            entries(dir.path()),
            before,
            "a refused run left a file behind"
        );
    }
}

/// The FMU as an archive `resources/Sized.fmu` in an SSP directory of two components, `a`
/// and `b`, with no connections.
fn system(dir: &Path) -> PathBuf {
    use std::io::Write;
    let unpacked = sized(dir);
    let ssp = dir.join("ssp");
    fs::create_dir_all(ssp.join("resources")).unwrap();
    let mut zip = zip::ZipWriter::new(fs::File::create(ssp.join("resources/Sized.fmu")).unwrap());
    let options = zip::write::SimpleFileOptions::default();
    for entry in ["modelDescription.xml", "binaries/x86_64-linux/Sized.so"] {
        zip.start_file(entry, options).unwrap();
        zip.write_all(&fs::read(unpacked.join(entry)).unwrap())
            .unwrap();
    }
    zip.finish().unwrap();
    let component = |name: &str| {
        format!(
            "<ssd:Component name=\"{name}\" type=\"application/x-fmu-sharedlibrary\" \
             source=\"resources/Sized.fmu\"/>"
        )
    };
    fs::write(
        ssp.join("SystemStructure.ssd"),
        format!(
            "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<ssd:SystemStructureDescription \
             xmlns:ssd=\"http://ssp-standard.org/SSP1/SystemStructureDescription\" \
             version=\"1.0\" name=\"Two\"><ssd:System name=\"Two\"><ssd:Elements>{}{}\
             </ssd:Elements></ssd:System></ssd:SystemStructureDescription>\n",
            component("a"),
            component("b")
        ),
    )
    .unwrap();
    ssp
}

/// In a system each component takes its own size: `a.n` reaches `a` only.
#[test]
fn each_component_of_a_system_takes_its_own_structure() {
    let dir = tempfile::tempdir().unwrap();
    let ssp = system(dir.path());
    let out = dir.path().join("r.csv");
    let outcome = run(&ssp, &out, &["--param", "a.n=3"]);
    assert_eq!(outcome.code, Some(0), "{}", outcome.stderr);
    let text = fs::read_to_string(&out).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines[0], "time,a.y[1],a.y[2],a.y[3],b.y[1],b.y[2]");
    assert_eq!(lines[2], "0.5,1.5,3.0,4.5,1.5,3.0");
}
