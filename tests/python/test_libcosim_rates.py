"""Several rates against libcosim (libcosimpy, pinned in requirements.txt), which reads the
same `osp:StepSizeHint` from the same SSD: its fixed-step algorithm steps each due
component by `f h`, then passes values where both ends have just completed a step, which
is `cosim run --algorithm jacobi --constant-step` with the same factors.

libcosim's last-value observer is read after each base step; a component inside a longer
step shows there the values of its last completed step, as cosim's rows do.
"""

from __future__ import annotations

import shutil
import zipfile
from pathlib import Path

import numpy as np

from conftest import fmu_path

import cosim

try:
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimManipulator import CosimManipulator
    from libcosimpy.CosimObserver import CosimObserver
except ImportError as e:  # pragma: no cover - a setup problem, said in one line
    raise ImportError(f"libcosimpy is not installed ({e}): it is pinned in "
                      "tests/python/requirements.txt") from e

log_output_level(CosimLogLevel.ERROR)

HINT = ('<ssd:Annotations><ssc:Annotation type="com.opensimulationplatform">'
        '<osp:StepSizeHint xmlns:osp="http://opensimulationplatform.com/SSP/OSPAnnotations" '
        'value="{}"/></ssc:Annotation></ssd:Annotations>')


def hinted(ssd: str, hints: dict[str, float]) -> str:
    """The SSD text with each named component given its step size hint."""
    for name, value in hints.items():
        begin = ssd.index(f'<ssd:Component name="{name}"')
        end = ssd.index("</ssd:Component>", begin)
        ssd = ssd[:end] + HINT.format(value) + ssd[end:]
    return ssd


def libcosim_rows(ssp: Path, step: float, steps: int, columns: list[str],
                  initial: dict[str, float] | None = None,
                  scenario: Path | None = None) -> np.ndarray:
    """libcosim's values of `columns` (`instance.variable`) after each of `steps` steps,
    with `scenario` run by its scenario manager."""
    execution = CosimExecution.from_ssp_file(str(ssp), step_size=round(step * 1e9))
    observer = CosimObserver.create_last_value()
    execution.add_observer(observer)
    if scenario is not None:
        manager = CosimManipulator.create_scenario_manager()
        execution.add_manipulator(manager)
        assert execution.load_scenario(manager, str(scenario)), "libcosim refused the scenario"

    def reference(column):
        instance, variable = column.split(".", 1)
        index = execution.slave_index_from_instance_name(instance)
        for v in execution.slave_variables(index):
            name = v.name.decode() if isinstance(v.name, bytes) else v.name
            if name == variable:
                return index, v.reference
        raise AssertionError(f"libcosim has no {column}")

    for column, value in (initial or {}).items():
        execution.real_initial_value(*reference(column), float(value))
    refs = [reference(c) for c in columns]
    rows = []
    for _ in range(steps):
        assert execution.step(), "libcosim's step failed"
        rows.append([observer.last_real_values(i, [r])[0] for i, r in refs])
    return np.array(rows)


def cosim_rows(ssp: Path, step: float, steps: int, columns: list[str], **kwargs) -> np.ndarray:
    """cosim's rows after t0, as libcosim's semantics are reproduced."""
    rows = cosim.run(ssp, stop=steps * step, step=step, algorithm="jacobi",
                     constant_step=True, variables=columns, **kwargs)
    assert len(rows) == steps + 1
    return np.array([[row[c] for c in columns] for row in rows[1:]])


PAIR_SSD = """<?xml version="1.0" encoding="UTF-8"?>
<ssd:SystemStructureDescription xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription"
    xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon" version="1.0" name="Pair">
  <ssd:System name="Pair">
    <ssd:Elements>
      <ssd:Component name="counter" type="application/x-fmu-sharedlibrary" source="resources/Dahlquist.fmu">
        <ssd:Connectors><ssd:Connector name="x" kind="output"><ssc:Real/></ssd:Connector></ssd:Connectors>
      </ssd:Component>
      <ssd:Component name="sampler" type="application/x-fmu-sharedlibrary" source="resources/Feedthrough.fmu">
        <ssd:Connectors><ssd:Connector name="u" kind="input"><ssc:Real/></ssd:Connector></ssd:Connectors>
      </ssd:Component>
    </ssd:Elements>
    <ssd:Connections>
      <ssd:Connection startElement="counter" startConnector="x" endElement="sampler" endConnector="u"/>
    </ssd:Connections>
  </ssd:System>
</ssd:SystemStructureDescription>
"""


def test_a_counter_at_3_feeding_a_sampler_at_2_is_libcosims_table(tmp_path):
    """Whole seconds: both masters' values are whole numbers, compared exactly."""
    ssp = tmp_path / "pair"
    (ssp / "resources").mkdir(parents=True)
    for fmu in ("Dahlquist", "Feedthrough"):
        shutil.copy(fmu_path(f"test/{fmu}.fmu"), ssp / "resources" / f"{fmu}.fmu")
    (ssp / "SystemStructure.ssd").write_text(hinted(PAIR_SSD, {"counter": 3, "sampler": 2}))
    columns = ["counter.x", "sampler.y"]
    start = {"counter.lambda": 0.0, "counter.x0": 0.0, "counter.u": 1.0}
    theirs = libcosim_rows(ssp, 1.0, 12, columns, initial=start)
    ours = cosim_rows(ssp, 1.0, 12, columns, params=start)
    assert theirs[:, 0].tolist() == [0, 0, 3, 3, 3, 6, 6, 6, 9, 9, 9, 12]
    assert theirs[:, 1].tolist() == [0, 0, 0, 0, 0, 0, 0, 6, 6, 6, 6, 6]
    assert np.array_equal(ours, theirs)


def test_the_arm_with_its_controller_every_4_steps_is_libcosims(tmp_path):
    """The arm, the controller stepping every 4 ms: libcosim and cosim agree to rounding
    (1e-12 of each column's largest value: the two masters do the same arithmetic in the
    FMUs, and differ only in how they carry the initial values); with one rate they are
    apart by far more, so the comparison sees the factor."""
    ssp = tmp_path / "arm"
    with zipfile.ZipFile(fmu_path("ArmControl.ssp")) as z:
        z.extractall(ssp)
    ssd = ssp / "SystemStructure.ssd"
    ssd.write_text(hinted(ssd.read_text(), {"controller": 0.004}))
    columns = ["plant.q1", "plant.q2", "controller.tau1", "controller.tau2"]
    theirs = libcosim_rows(ssp, 0.001, 200, columns)
    ours = cosim_rows(ssp, 0.001, 200, columns)
    scale = np.abs(theirs).max(axis=0)
    worst = (np.abs(ours - theirs) / scale).max()
    assert worst <= 1e-12, f"cosim and libcosim differ by {worst:.3g} of a column's largest value"
    # The torque holds over the controller's steps: row j is the point j + 1, which shows
    # the value of the point j + 1 - (j + 1) % 4.
    tau = theirs[:, 2]
    assert all(tau[j] == tau[j - (j + 1) % 4] for j in range(3, len(tau)))
    assert len(set(tau[3::4].tolist())) == len(tau[3::4])
    single = cosim_rows(ssp, 0.001, 200, columns, step_of={"controller": 0.001})
    assert (np.abs(single - theirs) / scale).max() > 1e-3
