"""The one owner of the joint-name -> ``qpos`` / ``qvel`` address lookup.

A MuJoCo model stores each joint's position at ``model.jnt_qposadr[id]`` and its velocity at
``model.jnt_dofadr[id]``; every module that reads or writes Handroid's (or the FR3's) joints in a
``qpos`` / ``qvel`` vector takes those addresses, in a given name order, from
:func:`joint_addresses`, which also checks that the model has every name (the way mink's
``Configuration`` owns the model and checks what it is asked for). ``tests/test_joint_addresses.py``
fails if a by-name lookup of those arrays appears anywhere else.

Addresses index ``data.qpos`` (``model.nq`` entries) and ``data.qvel`` (``model.nv`` entries).
For a hinge or slide joint each is one entry; a free joint's position starts at its qpos address
(3 position + 4 quaternion entries) and its velocity at its dof address (6 entries).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from handroid_data.errors import HandroidError

if TYPE_CHECKING:
    import mujoco


class JointNotFoundError(HandroidError):
    """Raised when a model lacks joints it was asked for; names the joints and the model."""


def model_name(model: mujoco.MjModel) -> str:
    """The model's name (``<mujoco model="...">``), or ``'<unnamed>'``."""
    name = bytes(model.names[: model.names.index(b"\0")]).decode() if model.names else ""
    return name or "<unnamed>"


@dataclass(frozen=True)
class JointAddresses:
    """The addresses of named joints in one model, in the order the names were given.

    Args:
        names: the joint names, in the order of the arrays below.
        ids: joint ids (``model.jnt_*`` rows), shape ``(len(names),)``, int32.
        qpos: ``data.qpos`` address of each joint's first position entry, shape ``(len(names),)``.
        dof: ``data.qvel`` address of each joint's first velocity entry, shape ``(len(names),)``.
    """

    names: tuple[str, ...]
    ids: np.ndarray
    qpos: np.ndarray
    dof: np.ndarray


def joint_addresses(
    model: mujoco.MjModel, names: Sequence[str], error: type[HandroidError] = JointNotFoundError
) -> JointAddresses:
    """The ids and ``qpos`` / ``qvel`` addresses of ``names`` in ``model``.

    Args:
        model: the compiled MuJoCo model.
        names: joint names, in the order the returned arrays follow.
        error: the error raised for a missing name (a caller's own :class:`HandroidError`
            subclass, so its users catch one type; :class:`JointNotFoundError` by default).

    Returns:
        A :class:`JointAddresses` whose arrays are int32 arrays of ``len(names)`` entries.

    Raises:
        JointNotFoundError: ``model`` has no joint of one or more of ``names`` (the message
            names every missing one, the model and the expected names), or ``error``.
    """
    import mujoco

    names = tuple(names)
    ids = np.array([mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, n) for n in names], dtype=np.int32)
    missing = [n for n, i in zip(names, ids, strict=True) if i < 0]
    if missing:
        raise error(
            f"model {model_name(model)!r}: no joint {', '.join(repr(n) for n in missing)}; "
            f"expected the joints {list(names)}"
        )
    return JointAddresses(names=names, ids=ids, qpos=model.jnt_qposadr[ids], dof=model.jnt_dofadr[ids])


def has_joints(model: mujoco.MjModel, names: Sequence[str]) -> bool:
    """Whether ``model`` has a joint of every one of ``names`` (e.g. a scene with the FR3 arm)."""
    import mujoco

    return all(mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, n) >= 0 for n in names)


def qpos_address(model: mujoco.MjModel, name: str) -> int:
    """The ``data.qpos`` address of joint ``name`` (see :func:`joint_addresses`)."""
    return int(joint_addresses(model, [name]).qpos[0])


def dof_address(model: mujoco.MjModel, name: str) -> int:
    """The ``data.qvel`` address of joint ``name`` (see :func:`joint_addresses`)."""
    return int(joint_addresses(model, [name]).dof[0])
