//! An FMU whose binary calls the C math library without linking it (as 20-sim's do) loads
//! and runs, with libm's values: the importer makes libm's symbols available to the FMUs it
//! loads (see `importer::library`).
//!
//! The FMU is `tests/c/no_libm.c`, compiled here with the C compiler (`$CC`, else `cc`, a
//! prerequisite of the project) and without `-lm`.
//!
//! The check must run in a process that has no libm of its own, or a missing preload would
//! go unnoticed: `cosim` itself links libm as soon as any code in it calls a math function,
//! and so does every test built on libtest. Hence `harness = false` (no libtest), no math in
//! this file (tanh and sqrt are taken from libm by name once the importer has loaded it),
//! and a first check that libm is not loaded yet. The `cosim` runs after it, in-process and
//! under `--isolate`, check the same values end to end.

// A test binary without libtest: a failure is a panic.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

fn main() {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    glibc::main();
}

#[cfg(all(target_os = "linux", target_env = "gnu"))]
mod glibc {
    use std::path::{Path, PathBuf};
    use std::process::Command;

    use libloading::os::unix::{Library, RTLD_LAZY};
    use master::importer::{Fmu, InstanceOptions};
    use master::slave::Slave;

    /// glibc's `<dlfcn.h>` value (libloading does not export it): look up, never load.
    const RTLD_NOLOAD: std::ffi::c_int = 0x4;

    const SOURCE: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/c/no_libm.c");

    const MODEL_DESCRIPTION: &str = r#"<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="no_libm" guid="{no-libm-test}"
    variableNamingConvention="flat" numberOfEventIndicators="0">
  <CoSimulation modelIdentifier="no_libm" canHandleVariableCommunicationStepSize="true"/>
  <ModelVariables>
    <ScalarVariable name="y" valueReference="0" causality="output" variability="continuous"><Real/></ScalarVariable>
    <ScalarVariable name="r" valueReference="1" causality="output" variability="continuous"><Real/></ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs><Unknown index="1" dependencies=""/><Unknown index="2" dependencies=""/></Outputs>
  </ModelStructure>
</fmiModelDescription>
"#;

    const STEP: f64 = 0.25;
    const STEPS: u32 = 8;

    fn compiler() -> Command {
        Command::new(std::env::var_os("CC").unwrap_or_else(|| "cc".into()))
    }

    /// Compiles the FMU's binary into an unpacked FMU directory under `dir`.
    fn build_fmu(dir: &Path) -> PathBuf {
        let fmu = dir.join("no_libm");
        let binaries = fmu.join("binaries/linux64");
        std::fs::create_dir_all(&binaries).unwrap();
        std::fs::write(fmu.join("modelDescription.xml"), MODEL_DESCRIPTION).unwrap();
        // -fno-builtin: every tanh and sqrt stays a call into libm, never an inlined
        // instruction or a constant the compiler folded.
        let flags = [
            "-shared",
            "-fPIC",
            "-O2",
            "-fno-builtin",
            "-fvisibility=hidden",
        ];

        // The premise: linked with "no undefined symbols", the binary fails on exactly the
        // math functions, so it depends on the host for them.
        let strict = compiler()
            .args(flags)
            .arg("-Wl,-z,defs")
            .arg("-o")
            .arg(dir.join("strict.so"))
            .arg(SOURCE)
            .output()
            .expect("a C compiler ($CC or cc) is a prerequisite");
        let said = String::from_utf8_lossy(&strict.stderr);
        assert!(!strict.status.success(), "linked without libm: {said}");
        assert!(said.contains("tanh") && said.contains("sqrt"), "{said}");

        let built = compiler()
            .args(flags)
            .arg("-o")
            .arg(binaries.join("no_libm.so"))
            .arg(SOURCE)
            .output()
            .unwrap();
        assert!(
            built.status.success(),
            "{}",
            String::from_utf8_lossy(&built.stderr)
        );
        fmu
    }

    fn libm_is_loaded() -> bool {
        // SAFETY: RTLD_NOLOAD only looks the library up; it runs no initialiser.
        unsafe { Library::open(Some("libm.so.6"), RTLD_LAZY | RTLD_NOLOAD) }.is_ok()
    }

    /// libm's tanh and sqrt of `t`, called by name (this file must not link libm itself).
    fn expected(t: f64) -> (f64, f64) {
        // SAFETY: libm is loaded (checked by the caller); both have the C signatures given.
        unsafe {
            let libm = Library::open(Some("libm.so.6"), RTLD_LAZY | RTLD_NOLOAD).unwrap();
            let tanh = libm.get::<extern "C" fn(f64) -> f64>(b"tanh\0").unwrap();
            let sqrt = libm.get::<extern "C" fn(f64) -> f64>(b"sqrt\0").unwrap();
            (tanh(t), sqrt(t))
        }
    }

    fn through_the_importer(fmu: &Path) {
        assert!(
            !libm_is_loaded(),
            "this test process has libm loaded already (something it links calls into libm), \
         so it cannot show that the importer provides it: keep its dependencies minimal"
        );
        let loaded = Fmu::load(fmu).unwrap_or_else(|e| panic!("the importer: {e}"));
        assert!(libm_is_loaded(), "the importer loaded the FMU without libm");
        let mut instance = loaded
            .instantiate("no_libm", &InstanceOptions::default())
            .unwrap();
        instance.setup_experiment(None, 0.0, None).unwrap();
        instance.enter_initialization_mode().unwrap();
        instance.exit_initialization_mode().unwrap();
        for k in 0..STEPS {
            instance
                .do_step(f64::from(k) * STEP, STEP)
                .unwrap_or_else(|e| panic!("step {k}: {e}"));
            let t = f64::from(k + 1) * STEP;
            let mut got = [0.0; 2];
            instance.get_real(&[0, 1], &mut got).unwrap();
            let (tanh, sqrt) = expected(t);
            assert_eq!(got[0].to_bits(), tanh.to_bits(), "tanh({t})");
            assert_eq!(got[1].to_bits(), sqrt.to_bits(), "sqrt({t})");
        }
        instance.terminate().unwrap();
    }

    fn through_cosim(fmu: &Path, out: &Path, extra: &[&str]) {
        let done = Command::new(env!("CARGO_BIN_EXE_cosim"))
            .arg("run")
            .arg(fmu)
            .args(["--stop", "2", "--step", "0.25", "--out"])
            .arg(out)
            .args(extra)
            .output()
            .unwrap();
        assert!(
            done.status.success(),
            "cosim {extra:?}: {}",
            String::from_utf8_lossy(&done.stderr)
        );
        let text = std::fs::read_to_string(out).unwrap();
        let mut lines = text.lines();
        assert_eq!(lines.next(), Some("time,y,r"));
        let rows: Vec<Vec<f64>> = lines
            .map(|line| line.split(',').map(|x| x.parse().unwrap()).collect())
            .collect();
        assert_eq!(rows.len(), STEPS as usize + 1, "{extra:?}");
        for (k, row) in (0u32..).zip(&rows) {
            let t = f64::from(k) * STEP;
            let (tanh, sqrt) = expected(t);
            assert_eq!(row[0].to_bits(), t.to_bits(), "{extra:?} row {k}");
            assert_eq!(row[1].to_bits(), tanh.to_bits(), "{extra:?} tanh({t})");
            assert_eq!(row[2].to_bits(), sqrt.to_bits(), "{extra:?} sqrt({t})");
        }
    }

    pub fn main() {
        let dir = tempfile::tempdir().unwrap();
        let fmu = build_fmu(dir.path());
        through_the_importer(&fmu);
        through_cosim(&fmu, &dir.path().join("in-process.csv"), &[]);
        through_cosim(&fmu, &dir.path().join("isolated.csv"), &["--isolate"]);
        println!("libm_fmu: an FMU that calls libm without linking it runs with libm's values: ok");
    }
}
