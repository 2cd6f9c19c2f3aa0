"""The binaries the checks run, as cargo builds them now: never a stale file at a fixed path.

`cargo xtask test` builds them and passes their paths (COSIM_BIN, RUST_FMI_HOST); run by
hand, pytest builds them here with cargo (a no-op when they are up to date) and takes each
path from cargo's own report of what it built, in whatever target directory cargo uses.
"""

from __future__ import annotations

import json
import os
import subprocess
from functools import cache
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
RUST_FMI_HOST_DIR = ROOT / "tests" / "rust-fmi-host"


def cargo_build(args: list[str], binary: str, env: dict[str, str] | None = None) -> Path:
    """Runs `cargo build ARGS` and returns the executable cargo reports for `binary`."""
    cargo = os.environ.get("CARGO", "cargo")
    command = [cargo, "build", *args, "--message-format=json-render-diagnostics"]
    done = subprocess.run(command, cwd=ROOT, capture_output=True, text=True,
                          env=None if env is None else {**os.environ, **env})
    if done.returncode != 0:
        # The end of cargo's output holds the error; the progress lines before it do not.
        tail = "\n".join(done.stderr.strip().splitlines()[-25:])
        raise AssertionError(f"{' '.join(command)} failed:\n{tail}")
    for line in done.stdout.splitlines():
        message = json.loads(line)
        target = message.get("target", {})
        if (message.get("reason") == "compiler-artifact" and target.get("name") == binary
                and "bin" in target.get("kind", []) and message.get("executable")):
            return Path(message["executable"])
    raise AssertionError(f"{' '.join(command)} reported no executable {binary}")


@cache
def cosim_binary() -> Path:
    """`cosim`: COSIM_BIN, or the debug build cargo makes now."""
    if os.environ.get("COSIM_BIN"):
        return Path(os.environ["COSIM_BIN"])
    return cargo_build(["-p", "cosim", "--bin", "cosim"], "cosim")


@cache
def rust_fmi_host() -> Path:
    """tests/rust-fmi-host: RUST_FMI_HOST, or the release build cargo makes now in the
    host's own target directory, as `cargo xtask test` builds it (xtask/src/rust_fmi.rs;
    its build needs libclang)."""
    if os.environ.get("RUST_FMI_HOST"):
        return Path(os.environ["RUST_FMI_HOST"])
    return cargo_build(
        ["--release", "--locked", "--manifest-path", str(RUST_FMI_HOST_DIR / "Cargo.toml")],
        "rust-fmi-host", env={"CARGO_TARGET_DIR": str(RUST_FMI_HOST_DIR / "target")})
