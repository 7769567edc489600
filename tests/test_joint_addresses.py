"""The joint-name -> qpos / dof address lookup has one owner, :mod:`handroid_data.joint_addresses`.

Every ``.py`` file of the packages is parsed with :mod:`ast`; a subscript of ``jnt_qposadr`` or
``jnt_dofadr`` anywhere else fails, unless its enclosing function is in :data:`ALLOWED` with
the reason (today: the floating base, a free joint found by its type on Handroid's root body,
not by a name). An entry that no longer matches the code fails too, so the list only shrinks.
"""

from __future__ import annotations

import ast
from pathlib import Path

import mujoco
import numpy as np
import pytest

from handroid_data.errors import HandroidError
from handroid_data.joint_addresses import (
    JointNotFoundError,
    dof_address,
    has_joints,
    joint_addresses,
    qpos_address,
)

REPO = Path(__file__).resolve().parents[1]
PACKAGES = ("handroid_data", "envs", "recorders", "policies", "plugins")
OWNER = "handroid_data/joint_addresses.py"
ADDRESS_ARRAYS = frozenset({"jnt_qposadr", "jnt_dofadr"})
ALLOWED: dict[tuple[str, str], str] = {
    # The free joint of Handroid's root body, found by type (robot_root_joint), not by name:
    # its 7 qpos / 6 dof entries are sliced from its first address.
    ("envs/humanoid_batch.py", "HumanoidBatch.__init__"): "root free joint: root_qadr / root_vadr",
    ("envs/tracking_task.py", "TrackingReference.start_states"): "root free joint: base velocity, quaternion",
    ("handroid_data/reference_motion.py", "start_qpos"): "root free joint: the base pose",
    ("policies/tracking/evaluate.py", "run_episode"): "root free joint: base velocity",
    ("policies/velocity/evaluate.py", "run_episode"): "root free joint: base velocity",
}
"""(file, enclosing function's qualified name) -> why it indexes the address arrays itself."""


def _address_lookups(path: Path) -> list[tuple[str, int]]:
    """(enclosing qualname, line) of every ``*.jnt_qposadr[...]`` / ``*.jnt_dofadr[...]`` in ``path``."""
    found: list[tuple[str, int]] = []

    def visit(node: ast.AST, scope: tuple[str, ...]) -> None:
        for child in ast.iter_child_nodes(node):
            if isinstance(child, ast.FunctionDef | ast.AsyncFunctionDef | ast.ClassDef):
                visit(child, (*scope, child.name))
                continue
            if (
                isinstance(child, ast.Subscript)
                and isinstance(child.value, ast.Attribute)
                and child.value.attr in ADDRESS_ARRAYS
            ):
                found.append((".".join(scope) or "<module>", child.lineno))
            visit(child, scope)

    visit(ast.parse(path.read_text(), filename=str(path)), ())
    return found


def _all_lookups() -> dict[tuple[str, str], list[int]]:
    lookups: dict[tuple[str, str], list[int]] = {}
    for package in PACKAGES:
        for path in sorted((REPO / package).rglob("*.py")):
            rel = path.relative_to(REPO).as_posix()
            if rel == OWNER:
                continue
            for scope, line in _address_lookups(path):
                lookups.setdefault((rel, scope), []).append(line)
    return lookups


def test_address_arrays_are_indexed_only_by_the_owner() -> None:
    stray = {key: lines for key, lines in _all_lookups().items() if key not in ALLOWED}
    assert not stray, (
        f"jnt_qposadr / jnt_dofadr indexed outside {OWNER}: {stray}; look the joints up with "
        "handroid_data.joint_addresses.joint_addresses (or list a free-joint use in ALLOWED with the reason)"
    )


def test_allowed_entries_still_exist() -> None:
    gone = sorted(set(ALLOWED) - set(_all_lookups()))
    assert not gone, f"ALLOWED entries no longer in the code (remove them): {gone}"


def test_the_scan_finds_a_by_name_lookup(tmp_path: Path) -> None:
    path = tmp_path / "m.py"
    path.write_text("def f(m):\n    return m.jnt_qposadr[m.joint('a').id]\n")
    assert _address_lookups(path) == [("f", 2)]


MODEL = """
<mujoco model="two_links">
  <worldbody>
    <body name="base">
      <freejoint name="root"/>
      <geom size="0.1"/>
      <body name="link">
        <joint name="a" type="hinge"/>
        <geom size="0.1"/>
        <body name="tip">
          <joint name="b" type="slide"/>
          <geom size="0.1"/>
        </body>
      </body>
    </body>
  </worldbody>
</mujoco>
"""


@pytest.fixture(scope="module")
def model() -> mujoco.MjModel:
    return mujoco.MjModel.from_xml_string(MODEL)


def test_addresses_follow_the_order_of_the_names(model: mujoco.MjModel) -> None:
    joints = joint_addresses(model, ["b", "a", "root"])
    assert joints.names == ("b", "a", "root")
    np.testing.assert_array_equal(joints.ids, [2, 1, 0])
    np.testing.assert_array_equal(joints.qpos, [8, 7, 0])
    np.testing.assert_array_equal(joints.dof, [7, 6, 0])
    assert qpos_address(model, "b") == 8 and dof_address(model, "b") == 7
    assert has_joints(model, ["a", "b"]) and not has_joints(model, ["a", "c"])


def test_missing_names_are_all_named_with_the_model(model: mujoco.MjModel) -> None:
    with pytest.raises(JointNotFoundError) as caught:
        joint_addresses(model, ["a", "x", "y"])
    assert isinstance(caught.value, HandroidError)
    assert str(caught.value) == "model 'two_links': no joint 'x', 'y'; expected the joints ['a', 'x', 'y']"


def test_a_caller_chooses_its_own_error(model: mujoco.MjModel) -> None:
    class ToolError(HandroidError):
        pass

    with pytest.raises(ToolError, match="no joint 'x'"):
        joint_addresses(model, ["x"], error=ToolError)
