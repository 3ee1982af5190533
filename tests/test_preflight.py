"""``sns-pin check`` catches what ``simulate`` would trip on: each newcomer's mistake gets its message."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest

from sns_pin import ConfigError, Controller, load_config
from sns_pin.cli import main
from sns_pin.simulation import simulate
from sns_pin.simulation.preflight import preflight

ROBOTS = Path(__file__).resolve().parent.parent / "robots"
DATA = Path(__file__).resolve().parent / "data"
PLANAR = (ROBOTS / "planar_6r.yaml").read_text()
Q0 = PLANAR[PLANAR.index("q0: [") : PLANAR.index("]", PLANAR.index("q0: [")) + 1]
LIMITS = "position: {min: -1.5707963267948966, max: 1.5707963267948966}"


@pytest.fixture
def write(tmp_path):
    shutil.copy(ROBOTS / "planar_6r.urdf", tmp_path)

    def written(text: str, name: str = "robot.yaml") -> Path:
        path = tmp_path / name
        path.write_text(text)
        return path

    return written


def findings_of(path: Path) -> list[str]:
    return [str(f) for f in preflight(Controller(load_config(path)))]


def test_the_shipped_configs_have_no_finding():
    for name in ("planar_6r.yaml", "panda.yaml", "panda_wall.yaml"):
        assert findings_of(ROBOTS / name) == [], name


def test_a_q0_of_the_wrong_length_is_refused_by_check_before_simulate(write, capsys):
    path = write(PLANAR.replace(Q0, "q0: [0.5, -0.5, -0.5, 1.0]"))
    assert main(["check", str(path)]) == 2
    err = capsys.readouterr().err
    assert "simulation.q0: got 4 values for a model with nq = 6" in err and "robot.yaml:" in err
    with pytest.raises(ConfigError, match="got 4 values"):
        simulate(Controller(load_config(path)), progress=False)


def test_a_start_outside_the_joint_limits_names_the_rows_and_the_recovery(write):
    path = write(PLANAR.replace(Q0, "q0: [2.0, -0.5236, -0.5236, 1.0472, -0.5236, -0.5236]"))
    findings = findings_of(path)
    assert findings[0].startswith("row joint1: starts 0.4292 rad above its bound 1.571")  # a revolute joint: rad
    assert "recovery policy moves it back at up to 1 rad/s and never further out" in findings[0]
    assert findings[-2].startswith("row cp6.y: starts 1.312 m above its bound 1")  # the arm turned: its points too
    # cp6.y must come back at its 0.8 m/s, and all six joints at 1 rad/s move it at 0.5449 m/s at most (its
    # Jacobian row's absolute sum): no velocity is inside every box at the first step
    J = Controller(load_config(path)).problem(np.array([2.0, -0.5236, -0.5236, 1.0472, -0.5236, -0.5236])).A[-1]
    most = f"{np.abs(J).sum():.4g}"
    assert findings[-1].startswith(f"row cp6.y: must move back at 0.8 m/s at first, and the joints' velocity limits"
                                   f" give it at most {most}: it moves back slower, at the pace")  # fmt: skip


def test_a_continuous_joint_needs_its_cos_sin_pair(tmp_path):
    text = f"""
robot: {{urdf: {DATA / "gripper_arm.urdf"}}}
sampling_time: 0.01
task: {{frame: finger_b, components: [y]}}
simulation: {{q0: [0.5, 0.0, 0.01]}}
"""
    path = tmp_path / "gripper.yaml"
    path.write_text(text.replace("[0.5, 0.0, 0.01]", "[0.5, 0.0, 0.0, 0.01]"))
    with pytest.raises(ConfigError, match=r"joint 'spin' is continuous: q0\[0:2\] = \[0.5, 0.0\] is its \(cos, sin\)"):
        preflight(Controller(load_config(path)))
    path.write_text(text)
    with pytest.raises(ConfigError, match=r"nq = 4 \(nv = 3\); joints with nq != 1: spin \(2\), finger_b_joint \(0\)"):
        preflight(Controller(load_config(path)))
    path.write_text(text.replace("[0.5, 0.0, 0.01]", "[0.8775825618903728, 0.479425538604203, 0.0, 0.01]"))
    assert preflight(Controller(load_config(path))) == []


@pytest.mark.parametrize(
    ("old", "new", "fragment"),
    [
        ("sampling_time: 0.001", "sampling_time: 1", "1 s is a long control period"),
        (
            "{name: cp2, frame: joint2, components: [y], position: {min: -1.1, max: 1.0}",
            "{name: cp2, frame: joint2, components: [y], position: {min: -1100, max: 1000}",
            "row cp2.y: bounds [-1100, 1000] m are more than 20 m from the world origin: millimetres?",
        ),
        (LIMITS, "position: {min: -170, max: 170}", "look like degrees"),
        (LIMITS, "position: {min: -170, max: 170}", "wider than the URDF's"),
        (
            "velocity: {min: -1.0, max: 1.0}",
            "velocity: {min: -60.0, max: 60.0}",
            "joint joint1: velocity limits [-60, 60] rad/s are faster than the URDF's 1",
        ),
        (Q0, "q0: [30, -30, -30, 60, -30, -30]", "simulation.q0: joint1 starts at 30: degrees? (q0 is in rad)"),
        (Q0, "q0: [0, 0, 0, 0, 0, 0]", "a singularity of the task"),
    ],
)
def test_plausibility_warnings_do_not_stop_the_run(write, old, new, fragment):
    assert old in PLANAR
    findings = findings_of(write(PLANAR.replace(old, new)))
    assert any(fragment in f for f in findings), findings


def test_faster_than_the_urdf_is_checked_on_continuous_joints_and_not_on_a_mimics_leader(tmp_path):
    """'spin' is continuous (no scalar position: it was skipped), and a mimic with multiplier 1 was compared with
    the velocity limit of the joint it follows; its own URDF limit is the reader's."""
    urdf = (DATA / "gripper_arm.urdf").read_text()
    urdf = urdf.replace('multiplier="2.0" offset="-0.01"', 'multiplier="1.0" offset="0.0"')
    urdf = urdf.replace(
        '<limit lower="0.0" upper="0.04" effort="10" velocity="0.1"/>\n    <mimic',
        '<limit lower="0.0" upper="0.04" effort="10" velocity="0.3"/>\n    <mimic',
    )
    (tmp_path / "gripper.urdf").write_text(urdf)
    path = tmp_path / "gripper.yaml"
    path.write_text(
        "robot: {urdf: gripper.urdf}\nsampling_time: 0.01\ntask: {frame: finger_b, components: [y]}\n"
        "joint_limits: {joints: {spin: {velocity: 5.0}}}\n"
    )
    findings = findings_of(path)
    assert "joint spin: velocity limits [-5, 5] rad/s are faster than the URDF's 2" in findings, findings
    assert not [f for f in findings if "finger_b" in f], findings  # 0.3, its own, against its leader's 0.1


def test_a_missing_mesh_is_a_config_error_at_check_naming_the_fix(tmp_path, capsys):
    urdf = (ROBOTS / "planar_6r.urdf").read_text()
    visual = '<visual><geometry><mesh filename="package://missing_pkg/meshes/link1.stl"/></geometry></visual>'
    first_link = urdf.index("<link name=", urdf.index("<link name=") + 1)
    close = urdf.index(">", first_link) + 1
    (tmp_path / "planar_6r.urdf").write_text(urdf[:close] + visual + urdf[close:])
    path = tmp_path / "robot.yaml"
    path.write_text(PLANAR)
    assert main(["check", str(path)]) == 2
    err = capsys.readouterr().err
    assert "robot.package_dirs" in err and "missing_pkg/meshes/link1.stl" in err and "robot.yaml" in err
    assert "a folder that holds the folder 'missing_pkg'" in " ".join(err.split()), err  # which folder to give
    assert main(["simulate", str(path), "--out", str(tmp_path / "out")]) == 2  # before the first step
    assert not (tmp_path / "out").exists()
