"""Needs the third-party FMU corpus beside the checkout (`../shared/fmus`, or COSIM_CORPUS) for
its FMUs; skipped when it is absent, failed then under CI=true. Our own FMUs
(`cargo xtask fmus`) are checked either way.

`cosim info --json` against fmpy 0.3.32's `read_model_description` on every FMU: the same
variables in the same order, with the same names, value references and type names (FMI 3.0's
`Float32`, `Int8`, `Binary`, `Clock` ...), and for FMI 2.0 and 3.0 the same causality,
variability and initial (fmpy applies the standards' defaults as cosim does) and the same
array dimensions, FMI 3.0's aliases listed with the variable they name (fmpy makes each a
variable of its own). FMI 1.0 is compared on names, value references and types only: fmpy reads its
causalities and variabilities as FMI 2.0's, cosim shows them as FMI 1.0 writes them. An
FMI 2.0 input has no initial in cosim's (the standard's table gives it none), "exact" in
fmpy's.
"""

from __future__ import annotations

import json
import os
import subprocess
from pathlib import Path

import pytest
from fmpy import read_model_description

from binaries import cosim_binary
from conftest import FMU_DIR, ROOT

CORPUS = Path(os.environ.get("COSIM_CORPUS", ROOT.parent / "shared" / "fmus"))


def info_json(path: Path) -> dict:
    done = subprocess.run([str(cosim_binary()), "info", "--json", str(path)],
                          capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout)


def dimensions(variable) -> list:
    out = []
    for d in variable.dimensions:
        if d.start is not None:
            out.append(int(d.start))
        else:
            out.append(int(d.valueReference))
    return out


def check(path: Path) -> None:
    md = read_model_description(str(path))
    document = info_json(path)
    shown = os.path.relpath(path, ROOT)
    ours = document["variables"]
    # fmpy lists an FMI 3.0 <Alias> as a variable of its own; cosim with the variable it names.
    theirs = [v for v in md.modelVariables if not v.alias]
    aliases = {}
    for v in md.modelVariables:
        if v.alias:
            aliases.setdefault(v.alias.name, []).append(v.name)
    assert document["fmi_version"] == md.fmiVersion, shown
    assert [v["name"] for v in ours] == [v.name for v in theirs], shown
    for o, t in zip(ours, theirs):
        where = f"{shown}: {t.name}"
        assert o["value_reference"] == t.valueReference, where
        assert o["type"] == t.type, where
        assert o["aliases"] == aliases.get(t.name, []), where
        if md.fmiVersion.startswith("1."):
            continue
        assert o["causality"] == t.causality, where
        assert o["variability"] == t.variability, where
        if md.fmiVersion.startswith("2.") and t.causality == "input":
            # FMI 2.0 gives an input no initial (its table has none for it); fmpy fills
            # in "exact", as FMI 3.0 does.
            assert o["initial"] is None, where
        else:
            assert o["initial"] == t.initial, where
        ours_dims = [d if isinstance(d, int) else d["value_reference"] for d in o["dimensions"]]
        assert ours_dims == dimensions(t), where


def all_fmus() -> list[Path]:
    own = sorted(FMU_DIR.rglob("*.fmu"))
    corpus = sorted(CORPUS.rglob("*.fmu")) if CORPUS.is_dir() else []
    return own + corpus


def test_our_fmus_are_described_as_fmpy_reads_them() -> None:
    own = sorted(FMU_DIR.rglob("*.fmu"))
    assert own, f"no FMUs under {FMU_DIR}: run `cargo xtask fmus` first"
    for path in own:
        check(path)


def test_the_corpus_is_described_as_fmpy_reads_it() -> None:
    if not CORPUS.is_dir():
        message = f"the third-party FMU corpus is not at {CORPUS}"
        if os.environ.get("CI") == "true":
            pytest.fail(message + "; under CI=true it is required")
        pytest.skip(message)
    fmus = sorted(CORPUS.rglob("*.fmu"))
    assert fmus
    for path in fmus:
        # fmpy refuses to read these (the problems `cosim validate` reports too).
        try:
            read_model_description(str(path))
        except Exception:
            continue
        check(path)
